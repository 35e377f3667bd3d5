"""Old import path of :mod:`mocap_gym.datasets.formats.video`, kept working: it *is* that module."""

import sys

from mocap_gym.datasets.formats import video as _moved

sys.modules[__name__] = _moved
