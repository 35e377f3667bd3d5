"""Old import path of :mod:`mocap_gym.datasets.formats.disk`, kept working: it *is* that module."""

import sys

from mocap_gym.datasets.formats import disk as _moved

sys.modules[__name__] = _moved
