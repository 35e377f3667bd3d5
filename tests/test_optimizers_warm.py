"""Warm starts (WarmState) and knobs of the zoo."""

from __future__ import annotations

import pickle

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import optimizers
from optimizers import Knob, WarmState

D = 5
BLOCKS = [[0, 1], [2, 3, 4]]
# (id, name, make() keywords) of every optimizer with warm starts
WARM = [
    ("apf", "apf", {}),
    ("psapf", "psapf", {"partitions": BLOCKS}),
    ("cmaes", "cmaes", {}),
    ("de", "de", {}),
    ("de-rand-1-bin", "de-rand-1-bin", {}),
    ("pso", "pso", {}),
    ("random", "random", {}),
    ("h-cmaes", "cmaes", {"hierarchy": BLOCKS}),
    ("h-pso", "pso", {"hierarchy": BLOCKS}),
]
IDS = [w[0] for w in WARM]


def sphere(centre: float):
    def f(x: np.ndarray) -> np.ndarray:
        return np.mean(((x - centre) / 2.0) ** 2, axis=1)

    return f


def run(opt: optimizers.Optimizer, fun) -> np.ndarray:
    rows = []
    while not opt.stop():
        x = opt.ask()
        rows.append(x)
        opt.tell(x, fun(x))
    return np.concatenate(rows)


def finished(name, opts, **kw) -> optimizers.Optimizer:
    opt = optimizers.make(name, dim=D, budget=120, rng=0, **opts, **kw)
    run(opt, sphere(0.3))
    return opt


def test_every_builtin_declares_warm_start_support():
    for name in optimizers.names():
        opt = optimizers.make(name, dim=D, budget=100, rng=0)
        assert opt.supports_warm_start, name


@pytest.mark.parametrize("case", WARM, ids=IDS)
def test_state_pickles_and_warm_start_is_seeded(case):
    _, name, opts = case
    state = finished(name, opts).warm_state()
    assert isinstance(state, WarmState) and state.dim == D
    back = pickle.loads(pickle.dumps(state))
    again = WarmState.from_bytes(state.to_bytes())
    runs = []
    for s in (state, back, again, state.to_bytes()):
        opt = optimizers.make(name, dim=D, budget=60, rng=5, warm_start=s, **opts)
        runs.append(run(opt, sphere(0.1)))
    for r in runs[1:]:
        np.testing.assert_array_equal(r, runs[0])
    if name != "random":  # random search over the whole box does not use its centre
        cold = optimizers.make(name, dim=D, budget=60, rng=5, **opts)
        assert not np.array_equal(run(cold, sphere(0.1)), runs[0])


@given(offset=st.lists(st.floats(-2, 2), min_size=D, max_size=D))
@settings(max_examples=25, deadline=None)
def test_recentring_shifts_positions_only(offset):
    off = np.array(offset)
    pso = optimizers.make("pso", dim=D, budget=30, rng=1)
    run(pso, sphere(0.3))
    s = pso.warm_state()
    r = s.recentred(off)
    for k in ("positions", "personal_bests"):
        np.testing.assert_allclose(r.payload[k], s.payload[k] - off)
    np.testing.assert_array_equal(r.payload["velocities"], s.payload["velocities"])
    np.testing.assert_allclose(r.recentred(-off).payload["positions"], s.payload["positions"])


def test_recentring_cmaes_and_hierarchical():
    off = np.arange(D) * 0.1
    cma = finished("cmaes", {}).warm_state()
    r = cma.recentred(off)
    np.testing.assert_allclose(r.payload["mean"], cma.payload["mean"] - off)
    np.testing.assert_array_equal(r.payload["C"], cma.payload["C"])
    assert r.payload["sigma"] == cma.payload["sigma"]
    h = finished("cmaes", {"hierarchy": BLOCKS}).warm_state()
    rh = h.recentred(off)
    for s, rs, b in zip(h.payload["steps"], rh.payload["steps"], BLOCKS, strict=True):
        np.testing.assert_allclose(rs.payload["mean"], s.payload["mean"] - off[b])
    with pytest.raises(ValueError, match="offset"):
        cma.recentred(np.zeros(D + 1))


def test_warm_cmaes_starts_with_the_carried_sigma_and_covariance():
    first = optimizers.make("cmaes", dim=D, budget=200, rng=0)
    run(first, sphere(0.3))
    state = first.warm_state().recentred(np.full(D, 0.2))
    nxt = optimizers.make("cmaes", dim=D, budget=100, rng=1, warm_start=state)
    assert nxt.sigma == state.payload["sigma"]
    np.testing.assert_allclose(nxt.es.sm.C, state.payload["C"])
    np.testing.assert_allclose(nxt.es.mean, state.payload["mean"])
    np.testing.assert_allclose(nxt.es.pc, state.payload["pc"])
    assert nxt.sigma < 0.5 * first.sigma0.max()  # it learnt something: not a fresh σ0
    x = nxt.ask()
    # the first generation is drawn from the carried distribution: its spread is the carried one
    assert np.std(x, axis=0).mean() < 3 * nxt.spread()
    nxt.tell(x, sphere(0.1)(x))
    run(nxt, sphere(0.1))
    assert nxt.result.fbest < 1e-3


def test_warm_apf_resumes_from_its_particles():
    first = optimizers.make("apf", dim=D, budget=200, rng=0)
    run(first, sphere(0.3))
    state = first.warm_state()
    nxt = optimizers.make("apf", dim=D, budget=100, rng=3, warm_start=state, spread0=0.0)
    x = nxt.ask()  # resampled by weight, not diffused (spread0=0)
    carried = {row.tobytes() for row in state.payload["particles"]}
    assert all(row.tobytes() in carried for row in x)
    np.testing.assert_allclose(nxt.mean(), state.payload["weights"] @ state.payload["particles"])


def test_warm_de_and_pso_evaluate_the_carried_population_first():
    de = finished("de", {})
    s = de.warm_state()
    nxt = optimizers.make("de", dim=D, budget=50, rng=9, warm_start=s)
    np.testing.assert_array_equal(nxt.ask(), s.payload["population"])
    np.testing.assert_array_equal(nxt.alphas, s.payload["alphas"])
    pso = finished("pso", {})
    s = pso.warm_state()
    nxt = optimizers.make("pso", dim=D, budget=50, rng=9, warm_start=s)
    np.testing.assert_array_equal(nxt.ask(), s.payload["positions"])
    np.testing.assert_array_equal(nxt.velocities, s.payload["velocities"])


def test_warm_hierarchical_gives_each_step_its_state():
    h = finished("cmaes", {"hierarchy": BLOCKS})
    s = h.warm_state()
    assert [st_.algorithm for st_ in s.payload["steps"]] == ["cmaes", "cmaes"]
    nxt = optimizers.make("cmaes", dim=D, budget=60, rng=2, hierarchy=BLOCKS, warm_start=s)
    inner = nxt.active()
    assert inner.sigma == s.payload["steps"][0].payload["sigma"]


def test_incompatible_states_are_refused():
    cma = finished("cmaes", {}).warm_state()
    with pytest.raises(ValueError, match="'pso' in dimension 5"):
        optimizers.make("pso", dim=D, budget=50, warm_start=cma)
    with pytest.raises(ValueError, match="dimension 6"):
        optimizers.make("cmaes", dim=6, budget=50, warm_start=cma)
    with pytest.raises(ValueError, match="WarmState"):
        optimizers.make("cmaes", dim=D, budget=50, warm_start={"mean": np.zeros(D)})
    with pytest.raises(ValueError, match="not a pickled WarmState"):
        optimizers.make("cmaes", dim=D, budget=50, warm_start=b"garbage")
    with pytest.raises(ValueError, match="pickled dict"):
        optimizers.make("cmaes", dim=D, budget=50, warm_start=pickle.dumps({"a": 1}))
    broken = WarmState("cmaes", D, {**cma.payload, "C": np.zeros((D, D))}, ("mean",))
    with pytest.raises(ValueError, match="positive definite"):
        optimizers.make("cmaes", dim=D, budget=50, warm_start=broken)
    missing = WarmState("cmaes", D, {"mean": np.zeros(D)}, ("mean",))
    with pytest.raises(ValueError, match="no 'sigma'"):
        optimizers.make("cmaes", dim=D, budget=50, warm_start=missing)
    nan = WarmState("pso", D, {k: np.full((10, D), np.nan) for k in ("positions",)})
    with pytest.raises(ValueError, match="corrupt"):
        optimizers.make("pso", dim=D, budget=50, warm_start=nan)
    de = finished("de", {}).warm_state()
    with pytest.raises(ValueError, match="shape"):
        optimizers.make("de", dim=D, budget=50, warm_start=de, popsize=12)
    h = finished("cmaes", {"hierarchy": BLOCKS}).warm_state()
    with pytest.raises(ValueError, match="partition layout"):
        optimizers.make("cmaes", dim=D, budget=50, hierarchy=[[0], [1, 2, 3, 4]], warm_start=h)
    with pytest.raises(ValueError, match="inner states of 'cmaes'"):
        optimizers.make("pso", dim=D, budget=50, hierarchy=BLOCKS, warm_start=h)
    with pytest.raises(ValueError, match="numbers"):
        WarmState("cmaes", D, {"mean": np.array(["a"] * D)})


def test_nevergrad_has_no_warm_start():
    ng = optimizers.make("ng:TwoPointsDE", dim=D, budget=20, rng=0)
    assert ng.supports_warm_start is False and ng.warm_state() is None
    state = finished("cmaes", {}).warm_state()
    with pytest.raises(ValueError, match="does not support warm starts"):
        optimizers.make("ng:TwoPointsDE", dim=D, budget=20, warm_start=state)


# ------------------------------------------------------------------------------------- knobs
KNOBS = {
    "cmaes": {"sigma"},
    "apf": {"survival_rate"},
    "psapf": {"survival_rate"},
    "pso": {"inertia"},
    "de": {"F", "CR"},
    "de-rand-1-bin": {"F", "CR"},
    "random": set(),
}


@pytest.mark.parametrize("name", sorted(KNOBS))
def test_knobs_are_declared_validated_and_settable(name):
    opt = optimizers.make(name, dim=D, budget=100, rng=0)
    specs = opt.knob_specs()
    assert set(specs) == KNOBS[name] == set(type(opt).knobs)
    for k, knob in specs.items():
        assert isinstance(knob, Knob)
        mid = knob.low + 0.5 * (knob.high - knob.low)
        opt.set_knob(k, mid)
        assert opt.get_knob(k) == pytest.approx(mid)
        assert getattr(opt, knob.attr) == pytest.approx(mid)
        for bad in (knob.high * 2 + 1, float("nan"), "0.5", True, 1j, None):
            with pytest.raises(ValueError, match=k):
                opt.set_knob(k, bad)
    with pytest.raises(ValueError, match="no knob"):
        opt.set_knob("nope", 1.0)
    assert np.isfinite(opt.spread()) and opt.spread() >= 0


def test_cmaes_sigma_knob_is_log_scaled_and_spread_is_sigma_on_the_unit_box():
    opt = optimizers.make("cmaes", dim=D, budget=100, rng=0, sigma0=0.3)
    knob = opt.knob_specs()["sigma"]
    assert (knob.low, knob.high, knob.scale) == (1e-4, 2.0, "log")
    assert opt.spread() == pytest.approx(0.3, rel=1e-3)  # C = I (up to pycma's tie-breaking)


def test_population_spread_is_the_mean_std_in_halfwidths():
    pso = optimizers.make("pso", lower=[0, 0], upper=[2, 4], budget=40, rng=0)
    x = pso.ask()
    assert pso.spread() == pytest.approx(np.mean(x.std(axis=0) / np.array([1.0, 2.0])))
    np.testing.assert_array_equal(pso.population, x)


def test_hierarchical_active_and_forwarded_knobs():
    h = optimizers.make("pso", dim=D, budget=100, rng=0, hierarchy=BLOCKS)
    assert h.inner is None
    inner = h.active()
    assert inner is h.inner and inner.dim == 2
    h.set_knob("inertia", 0.7)
    assert inner.inertia == 0.7 and h.get_knob("inertia") == 0.7
    assert set(h.knob_specs()) == {"inertia"}
    run(h, sphere(0.3))
    assert h.active() is None
    with pytest.raises(ValueError, match="every step has finished"):
        h.set_knob("inertia", 0.5)


def test_knob_declaration_is_checked():
    with pytest.raises(ValueError, match="low < high"):
        Knob("x", 1.0, 0.5)
    with pytest.raises(ValueError, match="log"):
        Knob("x", 0.0, 1.0, "log")
