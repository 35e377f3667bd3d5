"""Old import path of :mod:`mocap_gym.datasets.synthetic.background`, kept working: it *is* that module."""

import sys

from mocap_gym.datasets.synthetic import background as _moved

sys.modules[__name__] = _moved
