"""Old import path of :mod:`mocap_gym.datasets.formats.c3d`, kept working: it *is* that module."""

import sys

from mocap_gym.datasets.formats import c3d as _moved

sys.modules[__name__] = _moved
