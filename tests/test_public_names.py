"""The stable public names stay, each one path to its object; the removed paths stay removed.

``mocap_gym``'s top-level names, the env ids and ``optimizers``' names are the API that
examples, notebooks and other packages use (docs/architecture.md). A 0.x project keeps no
compatibility shims: an object has one import path, the module that defines it.
"""

from __future__ import annotations

import importlib
from pathlib import Path

import gymnasium as gym
import pytest

import mocap_gym
import optimizers

#: stable name of mocap_gym -> the module that defines it
MOCAP_GYM_NAMES = {
    "track": "mocap_gym.tracking.tracker",
    "TrackResult": "mocap_gym.tracking.tracker",
    "hold_baseline": "mocap_gym.tracking.tracker",
    "optimum_baseline": "mocap_gym.tracking.optimum",
    "get_sequence": "mocap_gym.datasets.suites",
    "load_sequence": "mocap_gym.datasets.formats.disk_read",
    "Protocol": "mocap_gym.problem.protocol",
    "PROTOCOLS": "mocap_gym.problem.protocol",
    "get_protocol": "mocap_gym.problem.protocol",
    "SequenceProblem": "mocap_gym.problem.frame",
    "FrameProblem": "mocap_gym.problem.frame",
}

#: stable name of optimizers -> the module that defines it
OPTIMIZERS_NAMES = {
    "make": "optimizers.registry",
    "names": "optimizers.registry",
    "options_of": "optimizers.registry",
    "register": "optimizers.registry",
    "Optimizer": "optimizers.optimizer",
    "Result": "optimizers.optimizer",
    "BudgetExhaustedError": "optimizers.optimizer",
    "minimize": "optimizers.optimizer",
    "GenerationalOptimizer": "optimizers.generational",
    "Hierarchical": "optimizers.hierarchical",
    "Knob": "optimizers.warm",
    "WarmState": "optimizers.warm",
    "apportion": "optimizers.blocks",
    "as_blocks": "optimizers.blocks",
    "BOUNDARIES": "optimizers.space",
}

ENV_IDS = {
    "mocap_gym/Frame-v0": "mocap_gym.envs.frame_env:FrameEnv",
    "mocap_gym/Control-v0": "mocap_gym.envs.control_env:ControlEnv",
}

#: modules removed by issue 22 (shims and re-export hubs)
REMOVED_MODULES = (
    "mocap_gym.datasets.background",
    "mocap_gym.datasets.c3d",
    "mocap_gym.datasets.format",
    "mocap_gym.datasets.humaneva",
    "mocap_gym.datasets.recording",
    "mocap_gym.datasets.scene",
    "mocap_gym.datasets.video",
    "mocap_gym.envs.problem",
    "mocap_gym.bench.stats",
    "optimizers.base",
)

#: aliases removed by issue 22: module -> names it no longer has
REMOVED_ALIASES = {
    "mocap_gym.tracking.tracker": ("Tracking",),
    "mocap_gym.bench.grid": ("load_sequence", "load_source", "register_sequence"),
    "mocap_gym.bench.runner": ("_statuses", "_write_grid_json"),
    "mocap_gym.problem": ("BudgetExhausted",),
    "mocap_gym.problem.algorithm": ("start_pose", "frame_rng", "frame_indices"),
    "mocap_gym.rendering.pyrender_backend": ("_CV_TO_GL", "_look_along", "_subdivide", "_Hull"),
}

#: names a module imports for its own use but no longer exports (``__all__``)
NOT_EXPORTED = {
    "mocap_gym.tracking.tracker": ("start_pose", "frame_rng", "frame_indices"),
    "mocap_gym.bench.runner": ("scan_results", "load_results", "read_grid_json", "write_run"),
}


@pytest.mark.parametrize(("name", "home"), sorted(MOCAP_GYM_NAMES.items()))
def test_mocap_gym_names_are_their_defining_modules_objects(name: str, home: str) -> None:
    obj = getattr(mocap_gym, name)
    assert obj is getattr(importlib.import_module(home), name)
    if callable(obj) and hasattr(obj, "__module__"):
        assert obj.__module__ == home  # defined there, not re-exported from elsewhere


def test_mocap_gym_lists_exactly_the_stable_names() -> None:
    assert set(mocap_gym.__all__) == {*MOCAP_GYM_NAMES, "ENV_IDS", "__version__"}
    assert tuple(mocap_gym.ENV_IDS) == tuple(ENV_IDS)


@pytest.mark.parametrize(("env_id", "entry_point"), sorted(ENV_IDS.items()))
def test_env_ids_are_registered(env_id: str, entry_point: str) -> None:
    spec = gym.spec(env_id)
    assert spec.entry_point == entry_point
    module, cls = entry_point.split(":")
    assert isinstance(getattr(importlib.import_module(module), cls), type)


@pytest.mark.parametrize(("name", "home"), sorted(OPTIMIZERS_NAMES.items()))
def test_optimizers_names_are_their_defining_modules_objects(name: str, home: str) -> None:
    assert getattr(optimizers, name) is getattr(importlib.import_module(home), name)


def test_optimizers_lists_exactly_the_stable_names() -> None:
    assert set(optimizers.__all__) == set(OPTIMIZERS_NAMES)
    assert "cmaes" in optimizers.names()


@pytest.mark.parametrize("module", REMOVED_MODULES)
def test_removed_modules_stay_removed(module: str) -> None:
    parent, leaf = module.rsplit(".", 1)
    folder = Path(importlib.import_module(parent).__path__[0])
    assert not (folder / f"{leaf}.py").exists() and not (folder / leaf).is_dir()


@pytest.mark.parametrize(("module", "names"), sorted(REMOVED_ALIASES.items()))
def test_removed_aliases_stay_removed(module: str, names: tuple[str, ...]) -> None:
    if module.endswith("pyrender_backend"):
        pytest.importorskip("pyrender")
    mod = importlib.import_module(module)
    assert [n for n in names if hasattr(mod, n)] == []


@pytest.mark.parametrize(("module", "names"), sorted(NOT_EXPORTED.items()))
def test_names_imported_for_use_are_not_exported(module: str, names: tuple[str, ...]) -> None:
    assert set(names).isdisjoint(importlib.import_module(module).__all__)


def test_the_frame_problem_has_no_tracking_alias() -> None:
    assert not hasattr(mocap_gym.FrameProblem, "tracking")
