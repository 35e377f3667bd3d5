"""``python -m mocap_gym.data``: the data command line (implemented in
:mod:`mocap_gym.datasets.cli`). The library itself lives in :mod:`mocap_gym.datasets`."""
