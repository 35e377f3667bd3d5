"""The protocol layer: protocols as data, the named protocols, and what each does to a frame."""

from __future__ import annotations

import math
import pickle

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mocap_gym.problem import (
    PROTOCOLS,
    FrameSolver,
    Protocol,
    SearchRules,
    family_of,
    frame_rng,
    get_protocol,
    parse_algorithm,
    resolve_protocol,
    sequence_problem,
    validate_algorithm,
)
from mocap_gym.tracking.tracker import track

# Tracks of the toy sequence (frames 0-2, budget 60, seed 7) measured with the code of main
# 9b6b8b2, before protocols were data: the eq.-20 error per frame and the sum of the poses.
BEFORE = {
    "cmaes": [172.01891305998373, 226.43987945168888, 247.88151739290566, 2571.346433358693],
    "h-cmaes": [0.0, 45.330760367409155, 63.56107683084313, 2867.4858864012367],
    "apf": [161.55872208186176, 205.9877590234778, 179.78832841428252, 2963.016761054349],
    "psapf": [282.8662784435581, 409.03666415118744, 392.4545697997355, 3675.3360929462115],
    "de": [171.17951092004807, 245.13489045322657, 211.02889233128494, 2717.223821117005],
    "h-pso": [0.0, 41.33680762475531, 46.871119247654555, 2866.949314762669],
    "pso": [143.11782331640921, 262.46031457839, 244.82263119321243, 3217.646546523541],
    "h-de": [0.0, 43.543222441524996, 45.770397501053495, 2867.592410428219],
}


@pytest.mark.parametrize("algorithm", sorted(BEFORE))
def test_paper_protocol_reproduces_the_tracks_from_before_protocols(toy_sequence, algorithm):
    r = track(toy_sequence, algorithm, protocol="paper", budget=60, seed=7, frames=range(3))
    got = [*r.error_mm.tolist(), float(r.poses.sum())]
    # rtol 1e-7: CMA-ES's eigendecomposition rounds differently on other CPUs (2.6e-10 seen)
    np.testing.assert_allclose(got, BEFORE[algorithm], rtol=1e-7, atol=1e-9)
    assert r.protocol == "paper"


def test_named_protocols():
    assert list(PROTOCOLS) == ["paper", "mmocap", "fair", "aided"]
    for name, p in PROTOCOLS.items():
        assert get_protocol(name) is p
        assert resolve_protocol(name) is p
        assert Protocol.from_dict(p.to_dict()) == p
        assert pickle.loads(pickle.dumps(p)) == p
        assert p.description
    fair = get_protocol("fair")
    # one rule for every family
    assert {family_of(n) for n in ("apf", "cmaes", "de", "pso")} == {"apf", "cmaes", "de", "pso"}
    rules = [fair.rules_for(n) for n in ("apf", "psapf", "cmaes", "h-de", "pso")]
    assert all(r == rules[0] for r in rules)
    assert fair.elitism == "all"
    assert resolve_protocol(None) is fair


def test_unknown_protocol_name_lists_the_known_ones():
    with pytest.raises(ValueError, match="paper, mmocap, fair, aided"):
        get_protocol("papr")


def test_toml_round_trip_and_errors(tmp_path):
    text = """
name = "mine"
rotation_radius = 0.4
translation_radius = 80
elitism = "all"
[rules.default]
init = "uniform"
spread = 0.3
estimate = "best"
[rules.apf]
init = "gaussian"
spread = {rotation = 0.05, translation = 10.0}
"""
    p = Protocol.from_toml(text)
    assert p.rotation_radius == 0.4 and p.rules_for("psapf").spread["translation"] == 10.0
    assert p.rules_for("ng:CMA") == p.rules["default"]
    f = tmp_path / "mine.toml"
    f.write_text(text)
    assert resolve_protocol(str(f)) == p
    with pytest.raises(ValueError, match=r"unknown protocol key\(s\) \['radius'\]"):
        Protocol.from_toml('name = "x"\nradius = 1')
    with pytest.raises(ValueError, match=r"unknown key\(s\) \['sigma'\] in rules.cmaes"):
        Protocol.from_toml('name = "x"\n[rules.cmaes]\nsigma = 1')
    with pytest.raises(ValueError, match="rotation_radius: expected a finite number > 0"):
        Protocol.from_toml('name = "x"\nrotation_radius = nan')
    with pytest.raises(ValueError, match="elitism: expected one of"):
        Protocol.from_toml('name = "x"\nelitism = "some"')
    with pytest.raises(ValueError, match="rules: expected families"):
        Protocol.from_toml('name = "x"\n[rules.bogus]\ninit = "default"')
    with pytest.raises(ValueError, match="not valid TOML"):
        Protocol.from_toml("name = ")
    with pytest.raises(ValueError, match="does not exist"):
        resolve_protocol(str(tmp_path / "missing.toml"))


_BAD = {
    "rotation_radius": [0, -1.0, math.inf, math.nan, "0.5", True, None],
    "translation_radius": [0.0, -5, math.inf, "100", False],
    "fitness": ["eq4", 1, None],
    "elitism": ["yes", True],
    "elitism_cost": ["cheap", 0],
    "carry": ["some", None],
    "split": ["odd", 2],
    "prediction": ["linear", 1.0],
    "prediction_damping": [-0.1, 1.5, math.nan, "0.5"],
    "name": ["", 3, None],
    "geometry": ["", 7],
}


@settings(max_examples=60, deadline=None)
@given(
    st.sampled_from(sorted(_BAD)).flatmap(lambda k: st.tuples(st.just(k), st.sampled_from(_BAD[k])))
)
def test_bad_protocol_values_name_the_key(case):
    key, value = case
    data = {**get_protocol("fair").to_dict(), key: value}
    with pytest.raises(ValueError, match=key if key != "name" else "name"):
        Protocol.from_dict(data)


_BAD_RULES = {
    "init": ["normal", 1],
    "spread": [0.0, -1, math.inf, "wide", {"rotation": 0.1}, {"rotation": 0.1, "translation": -1}],
    "boundary": ["wrap", None],
    "estimate": ["median", 0],
    "step_keep": ["sometimes"],
    "options": [3, "x"],
}


@settings(max_examples=40, deadline=None)
@given(
    st.sampled_from(sorted(_BAD_RULES)).flatmap(
        lambda k: st.tuples(st.just(k), st.sampled_from(_BAD_RULES[k]))
    )
)
def test_bad_rules_name_the_key(case):
    key, value = case
    rules = {"init": "gaussian", "spread": 0.2, key: value}
    with pytest.raises(ValueError, match=f"rules.{key}"):
        SearchRules(**rules)


def test_algorithm_names():
    a = parse_algorithm("h-cmaes")
    assert (a.label, a.base, a.hierarchical, a.family) == ("h-cmaes", "cmaes", True, "cmaes")
    p = parse_algorithm("psapf")
    assert p.label == "psapf" and not p.hierarchical and p.hierarchy is not None
    assert parse_algorithm("h-psapf").label == "psapf"
    with pytest.raises(ValueError, match="already hierarchical"):
        parse_algorithm("h-de", "paper")
    with pytest.raises(ValueError, match="hierarchy must be"):
        parse_algorithm("de", "six")


def test_fair_estimate_never_fits_worse_than_the_start_and_pays_for_it(toy_sequence):
    for alg in ("cmaes", "h-pso"):
        r = track(toy_sequence, alg, protocol="fair", budget=30, seed=1, frames=range(2))
        assert np.all(r.evaluations == 30)  # the start pose's evaluation is one of the 30
        sp = sequence_problem(toy_sequence, "fair")
        solver = FrameSolver(sp, alg, 30, "fair")
        problem, opt = solver.begin(0, toy_sequence.initial_pose, frame_rng(1, 0))
        assert problem.evaluations == 1 and problem.best_fitness == problem.start_fitness
        solver.run(problem, opt)
        est, _ = solver.end(problem, opt)
        assert problem.fitness_of(est[None])[0] <= problem.start_fitness


def test_frame_zero_from_the_truth_is_kept_under_fair_but_not_under_paper(toy_sequence):
    """The perfect start of frame 0 (the toy's initial pose is its first true pose)."""
    fair = track(toy_sequence, "cmaes", protocol="fair", budget=40, seed=0, frames=range(1))
    paper = track(toy_sequence, "cmaes", protocol="paper", budget=40, seed=0, frames=range(1))
    assert fair.error_mm[0] == pytest.approx(0.0, abs=1e-9)
    assert paper.error_mm[0] > 50.0  # sigma0 = one radius wrecks the perfect start


def test_mmocap_radii_and_xor_fitness(toy_sequence):
    sp = sequence_problem(toy_sequence, "mmocap")
    assert sp.fitness_kind == "xor"
    assert set(sp.layout.radius.tolist()) == {0.05, 50.0}
    p = sp.problem(0, toy_sequence.initial_pose, 10)
    # the true pose's own silhouettes: no differing pixel
    assert p.start_fitness == pytest.approx(0.0, abs=1e-12)
    worse = toy_sequence.initial_pose.copy()
    worse[0] += 200.0
    f = p.fitness_of(worse[None])[0]
    assert 0.0 < f < 1.0


def test_validate_algorithm_errors():
    validate_algorithm("h-cmaes", "39", 500, "fair")
    with pytest.raises(ValueError, match="reserves"):
        validate_algorithm("cmaes", "39", 1, "fair")
    with pytest.raises(ValueError, match="less than one evaluation"):
        validate_algorithm("h-pso", "39", 5, "paper")
    with pytest.raises(ValueError, match="budget must be an int"):
        validate_algorithm("pso", "39", 2.5, "paper")


def test_grid_runs_carry_the_protocol_and_differ_by_it():
    from mocap_gym.bench.grid import Grid

    g = Grid(
        algorithms=["cmaes"],
        layouts=["28"],
        budgets=[100],
        sequences=["builtin-small/S1_walking"],
        seeds=1,
        protocols=["paper", "fair"],
    )
    runs = g.runs()
    assert [r.protocol for r in runs] == ["paper", "fair"]
    assert runs[0].run_id != runs[1].run_id and runs[0].rng_seed != runs[1].rng_seed
    assert runs[1].protocol_object() == get_protocol("fair")
    assert Grid.from_dict(g.to_dict()).runs() == runs
    with pytest.raises(ValueError, match="unknown protocol"):
        Grid(algorithms=["cmaes"], protocols=["nope"])


def test_the_protocol_picks_the_geometry(toy_sequence):
    skinned = get_protocol("fair").replace(name="fair-skinned", geometry="skinned")
    sp = sequence_problem(toy_sequence, skinned)
    assert sp.renderer.geometry == "skinned" and sp.geometry == "skinned"
    assert sequence_problem(toy_sequence, "fair").renderer.geometry == "parts"
    with pytest.raises(ValueError, match="valid geometries"):
        sequence_problem(toy_sequence, get_protocol("fair").replace(geometry="voxels"))


def test_rules_an_optimizer_cannot_take_are_reported(toy_sequence):
    """nevergrad's optimizers take no first-population option: fair's init does not apply."""
    r = track(toy_sequence, "ng:OnePlusOne", protocol="fair", budget=20, frames=range(1))
    assert r.meta["unapplied_rules"] == ["init=gaussian"]
    assert track(toy_sequence, "cmaes", budget=20, frames=range(1)).meta["unapplied_rules"] == []
