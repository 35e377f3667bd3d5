"""Old import path of :mod:`mocap_gym.datasets.formats.humaneva`, kept working: it *is* that module."""

import sys

from mocap_gym.datasets.formats import humaneva as _moved

sys.modules[__name__] = _moved
