"""Entry point of ``python -m mocap_gym.data``; see :mod:`mocap_gym.datasets.cli`."""

import sys

from mocap_gym.datasets.cli import main

if __name__ == "__main__":
    sys.exit(main())
