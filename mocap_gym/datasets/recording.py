"""Old import path of :mod:`mocap_gym.datasets.synthetic.recording`, kept working: it *is* that module."""

import sys

from mocap_gym.datasets.synthetic import recording as _moved

sys.modules[__name__] = _moved
