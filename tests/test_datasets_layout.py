"""The datasets package's earlier flat module paths still import, as the moved modules."""

import importlib

import pytest

MOVED = {
    "mocap_gym.datasets.format": "mocap_gym.datasets.formats.disk",
    "mocap_gym.datasets.humaneva": "mocap_gym.datasets.formats.humaneva",
    "mocap_gym.datasets.c3d": "mocap_gym.datasets.formats.c3d",
    "mocap_gym.datasets.video": "mocap_gym.datasets.formats.video",
    "mocap_gym.datasets.background": "mocap_gym.datasets.synthetic.background",
    "mocap_gym.datasets.recording": "mocap_gym.datasets.synthetic.recording",
    "mocap_gym.datasets.scene": "mocap_gym.datasets.synthetic.scene",
}


@pytest.mark.parametrize(("old", "new"), sorted(MOVED.items()))
def test_old_path_is_the_moved_module(old, new):
    # the same module object: private names and monkeypatching reach the one implementation
    assert importlib.import_module(old) is importlib.import_module(new)


def test_one_sequence_resolver():
    from mocap_gym.bench import grid
    from mocap_gym.datasets import resolver

    assert grid.register_sequence is resolver.register_sequence
    assert grid.load_sequence is resolver.load_source
    assert grid.registered_sequences is resolver.registered_sequences
    assert grid.unregister_sequence is resolver.unregister_sequence
