"""Tests of mocap_gym.bench.grid: grids as data, validation before any run, run identity."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mocap_gym.bench.grid import Grid
from mocap_gym.bench.preset_files import preset_names
from mocap_gym.bench.run_spec import GridError
from mocap_gym.datasets.resolver import load_source, register_sequence, unregister_sequence


def _dummy_sequence():  # never loaded by these tests: validation does not load sequences
    raise RuntimeError("not meant to be loaded")


@pytest.fixture
def dummy():
    register_sequence("dummy", _dummy_sequence)
    register_sequence("dummy2", _dummy_sequence)
    yield "dummy"
    unregister_sequence("dummy")
    unregister_sequence("dummy2")


def _grid(**kw) -> Grid:
    base = {
        "algorithms": ["apf", "cmaes", "h-cmaes"],
        "layouts": ["39"],
        "budgets": [60],
        "sequences": ["dummy"],
        "seeds": 2,
        "seed": 3,
        "frames": 2,
    }
    base.update(kw)
    return Grid(**base)


# ---------------------------------------------------------------------------------- presets
def test_presets_ship_and_paper_is_the_spec_grid() -> None:
    assert {"paper", "quick", "smoke"} <= set(preset_names())
    paper = Grid.preset("paper")
    assert [a.name for a in paper.algorithms] == [
        "apf",
        "psapf",
        "cmaes",
        "h-cmaes",
        "de",
        "h-de",
        "pso",
        "h-pso",
    ]
    assert paper.layouts == ["28", "39"]
    assert paper.budgets == [500, 1500, 3000]
    assert paper.sequences == ["builtin-full"]
    assert paper.seed_indices() == list(range(30))
    assert paper.frames is None  # every frame
    smoke = Grid.preset("smoke")
    assert len(smoke.algorithms) == 2 and len(smoke.seed_indices()) == 2
    assert smoke.frame_range() == (0, 2)


@pytest.mark.parametrize(
    ("name", "runs"),
    [
        ("paper", 12960),
        ("quick", 144),
        ("quick-v1", 144),
        ("protocols", 1080),
        ("smoke", 4),
        ("zoo39", 360),
        ("full39", 144),
        ("cmu", 432),
    ],
)
def test_presets_validate_without_loading_sequences(name: str, runs: int) -> None:
    grid = Grid.preset(name).validate()
    ids = {r.run_id for r in grid.runs()}
    assert grid.size()["runs"] == runs == len(ids)


def test_unknown_preset_lists_presets() -> None:
    with pytest.raises(ValueError, match=r"unknown preset 'quik'.*quick"):
        Grid.preset("quik")


# ---------------------------------------------------------------------------------- files
def test_toml_yaml_and_dict_give_the_same_grid(tmp_path: Path, dummy: str) -> None:
    toml = tmp_path / "g.toml"
    toml.write_text(
        'name = "g"\nalgorithms = ["apf", {name = "de", options = {CR = 0.5}}]\n'
        'layouts = ["39"]\nbudgets = [60, 120]\nsequences = ["dummy"]\nseeds = [0, 4]\n'
        "seed = 9\nframes = [1, 3]\nresolution = [64, 48]\n",
        encoding="utf-8",
    )
    yaml = tmp_path / "g.yaml"
    yaml.write_text(
        "name: g\nalgorithms:\n  - apf\n  - {name: de, options: {CR: 0.5}}\nlayouts: ['39']\n"
        "budgets: [60, 120]\nsequences: [dummy]\nseeds: [0, 4]\nseed: 9\nframes: [1, 3]\n"
        "resolution: [64, 48]\n",
        encoding="utf-8",
    )
    a, b = Grid.load(toml), Grid.load(yaml)
    assert a.to_dict() == b.to_dict()
    assert Grid.from_dict(a.to_dict()).to_dict() == a.to_dict()
    assert [r.run_id for r in a.runs()] == [r.run_id for r in b.runs()]
    assert a.frame_range() == (1, 3) and a.resolution == (64, 48)
    assert a.validate() is a
    # JSON round trip (what grid.json stores)
    assert Grid.from_dict(json.loads(json.dumps(a.to_dict()))).runs() == a.runs()


def test_bad_files(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="does not exist"):
        Grid.load(tmp_path / "missing.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("algorithms = [", encoding="utf-8")
    with pytest.raises(ValueError, match="cannot parse"):
        Grid.load(bad)
    other = tmp_path / "g.ini"
    other.write_text("x", encoding="utf-8")
    with pytest.raises(ValueError, match=r"\.toml, \.yaml"):
        Grid.load(other)
    typo = tmp_path / "typo.toml"
    typo.write_text('algorithms = ["apf"]\nbudget = [500]\n', encoding="utf-8")
    with pytest.raises(GridError, match="'budget' \\(did you mean 'budgets'\\?\\)"):
        Grid.load(typo)
    with pytest.raises(GridError, match="needs 'algorithms'"):
        Grid.from_dict({"layouts": ["39"]})


# ---------------------------------------------------------------------------------- validation
def test_unknown_algorithm_lists_close_matches(dummy: str) -> None:
    with pytest.raises(GridError) as e:
        _grid(algorithms=["cmaess", "h-psoo"]).validate()
    msg = str(e.value)
    assert "unknown algorithm 'cmaess'; close matches: cmaes" in msg
    assert "unknown algorithm 'h-psoo'; close matches: h-pso" in msg
    assert len(e.value.problems) == 2


def test_unknown_option_names_the_accepted_ones(dummy: str) -> None:
    with pytest.raises(
        GridError, match=r"'de' does not take option\(s\) \['bogus'\]; it accepts: CR"
    ):
        _grid(algorithms=[{"name": "de", "options": {"bogus": 1}}]).validate()


def test_bad_option_value_is_caught_by_building_the_optimizer(dummy: str) -> None:
    with pytest.raises(GridError, match=r"'apf' with options .*cannot be built"):
        _grid(algorithms=[{"name": "apf", "options": {"survival_rate": 2.0}}]).validate()


def test_budget_below_an_optimizers_minimum(dummy: str) -> None:
    # APF needs one particle per layer (L = 10): budget 5 cannot work
    with pytest.raises(GridError, match="APF needs budget >= 10") as e:
        _grid(algorithms=["apf", "cmaes"], budgets=[5, 60]).validate()
    assert all("budget 5" in p for p in e.value.problems)
    # the hierarchical APF splits the budget over 6 steps: 30 → 5 per step < 10
    with pytest.raises(GridError, match=r"'h-apf'.*budget 30.*APF needs budget >= 10"):
        _grid(algorithms=["h-apf"], budgets=[30]).validate()
    _grid(algorithms=["h-apf"], budgets=[60], protocols=["paper"]).validate()
    # fair pays the start pose's evaluation from the budget: 59 left, 9 for the first step
    with pytest.raises(GridError, match=r"'h-apf'.*budget 60.*fair.*APF needs budget >= 10"):
        _grid(algorithms=["h-apf"], budgets=[60], protocols=["fair"]).validate()
    _grid(algorithms=["h-apf"], budgets=[61], protocols=["fair"]).validate()


def test_unknown_sequence_and_other_problems_reported_together(dummy: str) -> None:
    g = _grid(
        sequences=["dumy", "nosuite/S1_walking"],
        layouts=["39", "40"],
        seeds=0,
        frames=0,
        budgets=[0],
        backend="nope",
    )
    with pytest.raises(GridError) as e:
        g.validate()
    msg = str(e.value)
    assert "unknown sequence 'dumy'; close matches: dummy" in msg
    assert "unknown sequence 'nosuite/S1_walking'" in msg
    assert "unknown DOF layout '40'" in msg
    assert "seeds (a count) must be >= 1" in msg
    assert "frames (first N) must be >= 1" in msg
    assert "a budget is an int >= 1" in msg
    assert "unknown rendering backend 'nope'" in msg


def test_bad_seed_lists_and_frames(dummy: str) -> None:
    for seeds in ([], [0, 0], [-1], [1.5]):
        with pytest.raises(GridError, match="seed"):
            _grid(seeds=seeds).validate()
    with pytest.raises(GridError, match="0 <= start < stop"):
        _grid(frames=[3, 2]).validate()
    with pytest.raises(GridError, match="listed twice"):
        _grid(algorithms=["apf", "apf"]).validate()
    with pytest.raises(GridError, match="an algorithm is a name or a table"):
        _grid(algorithms=[{"name": "apf", "opts": {}}])


def test_module_function_sequences(dummy: str) -> None:
    g = _grid(sequences=["test_bench_grid:_dummy_sequence"])
    g.validate()
    (run, *_) = g.runs()
    assert run.sequence == "_dummy_sequence" and run.source == "py:test_bench_grid:_dummy_sequence"
    with pytest.raises(GridError, match="cannot import"):
        _grid(sequences=["no_such_module_xyz:f"]).validate()


def test_register_sequence_refuses_a_clash_and_lambdas_stay_local(dummy: str) -> None:
    with pytest.raises(ValueError, match="already registered"):
        register_sequence("dummy", lambda: None)
    register_sequence("dummy", _dummy_sequence)  # the same factory again is fine
    register_sequence("local", lambda: "a sequence")
    try:
        (run, *_) = _grid(sequences=["local"]).runs()
        assert run.source == "reg:local"  # only in this process (serial executor)
        assert load_source(run.source) == "a sequence"
    finally:
        unregister_sequence("local")
    with pytest.raises(ValueError, match="not importable"):
        load_source("reg:local")


# ---------------------------------------------------------------------------------- identity
def _paper_grid(**kw) -> Grid:
    return _grid(protocols=["paper"], **kw)


def test_run_ids_and_seeds_are_stable(dummy: str) -> None:
    runs = _paper_grid().runs()  # the paper's protocol: fixed by the paper, unlike fair's tuning
    assert len(runs) == 3 * 2
    # golden values: a change here changes every stored result's identity (bump FORMAT_VERSION)
    first = runs[0]
    assert (first.algorithm, first.seed, first.sequence) == ("apf", 0, "dummy")
    assert first.run_id == GOLDEN_RUN_ID
    assert first.rng_seed == GOLDEN_RNG_SEED
    assert len({r.run_id for r in runs}) == len(runs)
    assert len({r.rng_seed for r in runs}) == len(runs)
    assert all(0 <= r.rng_seed < 2**63 for r in runs)
    # the same run in another grid (other algorithms, other seed list) has the same identity
    other = _paper_grid(algorithms=["pso", "apf"], seeds=[1, 0]).runs()
    by_key = {(r.algorithm, r.seed): r for r in other}
    assert by_key[("apf", 0)] == first
    # the seed column is the seed index, shared by all algorithms of a problem
    assert {r.seed for r in runs} == {0, 1}
    # the context is part of the identity
    assert _paper_grid(seed=4).runs()[0].run_id != first.run_id
    assert _paper_grid(frames=3).runs()[0].run_id != first.run_id
    assert _paper_grid(seed=4).runs()[0].rng_seed != first.rng_seed
    # options are canonical: key order does not matter
    a = _paper_grid(algorithms=[{"name": "de", "options": {"CR": 0.5, "F": 0.4}}]).runs()[0]
    b = _paper_grid(algorithms=[{"name": "de", "options": {"F": 0.4, "CR": 0.5}}]).runs()[0]
    assert _grid().runs()[0].run_id != first.run_id  # the protocol is part of the identity
    assert a.run_id == b.run_id and a.options == '{"CR":0.5,"F":0.4}'


GOLDEN_RUN_ID = "650fba8b69d46bb2"  # the protocol (paper, by content) is part of the identity
GOLDEN_RNG_SEED = 6910146546907061171


def test_hierarchical_prefix() -> None:
    g = Grid(algorithms=["h-de", "de"], sequences=["x"])
    h, d = g.algorithms
    assert h.hierarchical and h.optimizer == "de" and not d.hierarchical


def test_paired_seeds_share_the_rng_seed_across_protocols(dummy: str) -> None:
    """Common random numbers: with ``paired_seeds`` runs that differ only in their protocol
    draw the same rng seed (still distinct runs); without it (the default) they do not."""
    base = {"algorithms": ["apf", "de"], "layouts": ["39"], "budgets": [60],
            "sequences": [dummy], "seeds": 2, "protocols": ["fair", "aided"]}  # fmt: skip
    for paired in (True, False):
        grid = Grid.from_dict({**base, "paired_seeds": paired})
        runs = grid.runs()
        assert len({r.run_id for r in runs}) == len(runs) == 8
        seeds: dict[tuple, set[int]] = {}
        for r in runs:
            seeds.setdefault((r.algorithm, r.seed), set()).add(r.rng_seed)
        assert all(len(s) == (1 if paired else 2) for s in seeds.values())
        assert len({next(iter(s)) for s in seeds.values()}) == 4  # other coordinates differ
        assert Grid.from_dict(grid.to_dict()).runs() == runs
    unpaired = Grid.from_dict(base).runs()  # the default keeps earlier run identities
    assert [r.run_id for r in unpaired] == [r.run_id for r in Grid.from_dict(
        {**base, "paired_seeds": False}).runs()]  # fmt: skip
    with pytest.raises(ValueError, match="paired_seeds must be true or false"):
        Grid.from_dict({**base, "paired_seeds": "yes"})


#: JSON/YAML values of every type, and per grid field those of a type it takes (as JSON text)
_VALUES = (1, 2.5, True, None, "39", [], [1], ["x"], [1, 2], [0, None], {}, {"a": 1})
_TAKES = {
    "name": {'"39"'},
    "description": {'"39"'},
    "backend": {'"39"'},
    "model_subject": {'"39"'},
    "layouts": {"1", '"39"', "[]", "[1]", '["x"]', "[1, 2]"},
    "budgets": {"1", "[]", "[1]", "[1, 2]"},
    "sequences": {'"39"', "[]", '["x"]'},
    "seeds": {"1", "[]", "[1]", "[1, 2]"},
    "seed": {"1"},
    "resolution": {"null", "[1, 2]"},
    "frames": {"1", "null", "[1, 2]", "[0, null]"},
    "anytime": {"true"},
    "paired_seeds": {"true"},
}


@settings(max_examples=80, deadline=None)
@given(field=st.sampled_from(sorted(_TAKES)), value=st.sampled_from(_VALUES))
def test_every_grid_field_of_the_wrong_type_is_named(tmp_path_factory, field, value) -> None:
    """A grid file whose field has a type the schema does not allow is refused, by name, when it
    is loaded (the other fields stay valid)."""
    if json.dumps(value) in _TAKES[field]:
        return
    p = tmp_path_factory.mktemp("g") / "g.yaml"
    p.write_text(json.dumps({"algorithms": ["cmaes"], field: value}))  # JSON is YAML
    with pytest.raises(GridError, match=rf"g\.yaml is not valid.*\n  - {field} must be "):
        Grid.load(p)


def test_every_schema_field_has_a_type_check() -> None:
    from mocap_gym.bench.grid_checks import FIELD_TYPES

    assert set(FIELD_TYPES) == {f.name for f in dataclasses.fields(Grid)}
    assert set(_TAKES) == set(FIELD_TYPES) - {"algorithms", "protocols"}
    for bad in (5, 2.5, None, True):
        for field in ("algorithms", "protocols"):
            with pytest.raises(GridError, match=rf"{field} must be "):
                Grid.from_dict({"algorithms": ["cmaes"], field: bad})
    with pytest.raises(GridError, match=r"name \(a string\)"):
        Grid.from_dict({"algorithms": [{"name": 5}]})


def test_the_main_job_can_test_every_finding_of_the_paper() -> None:
    """The main job's grid (``quick``): every pair of each of the paper's three findings has at
    least 9 paired problems and both layouts (28, 39) run, so that data in the paper's
    direction make every finding hold under Wilcoxon + Holm at 0.05."""
    from mocap_gym.bench.findings import findings_by_protocol

    from mocap_gym_bench_synthetic import synthetic_results

    grid = Grid.preset("quick").validate()
    assert set(grid.layouts) == {"28", "39"} and {a.name for a in grid.algorithms} == {
        "apf", "psapf", "cmaes", "h-cmaes", "de", "h-de", "pso", "h-pso",
    }  # fmt: skip
    runs = grid.runs()
    df = synthetic_results(
        layouts=grid.layouts,
        budgets=grid.budgets,
        sequences=sorted({r.sequence for r in runs}),
        seeds=grid.seed_indices(),
        n_frames=2,
        n_failed=0,
        nan_every=0,
    )
    assert df.groupby(["algorithm", "layout", "budget", "sequence", "seed"]).ngroups == len(runs)
    findings, pairs = findings_by_protocol(df)
    assert (pairs.loc[pairs["finding"].notna(), "n"] >= 9).all()
    assert len(pairs[pairs["finding"].notna()]) == 6 + 6 + 3
    assert (findings["verdict"] == "holds").all(), findings[["finding", "verdict", "reason"]]
