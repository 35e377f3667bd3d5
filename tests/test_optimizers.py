"""One suite over the whole optimizer registry (plus nevergrad and hierarchical variants)."""

from __future__ import annotations

import pickle
from typing import Any

import numpy as np
import pytest

import optimizers
from optimizers.apf import APF, find_beta, survival_rate_of
from optimizers.hierarchical import Hierarchical, apportion
from optimizers.optimizer import BudgetExhaustedError
from optimizers.pso import inertia_schedule

D = 10
BLOCKS = [[0, 1, 2], [3, 4, 5], [6, 7, 8, 9]]

# (id, registry name, make() keywords). Every built-in name must appear (checked below).
CASES: list[tuple[str, str, dict[str, Any]]] = [
    ("apf", "apf", {}),
    ("psapf", "psapf", {}),
    ("psapf-3", "psapf", {"partitions": BLOCKS}),
    ("cmaes", "cmaes", {}),
    ("de", "de", {}),
    ("de-rand-1-bin", "de-rand-1-bin", {}),
    ("pso", "pso", {}),
    ("random", "random", {}),
    ("ng:TwoPointsDE", "ng:TwoPointsDE", {}),
    ("ng:PSO", "ng:PSO", {}),
    ("ng:ParametrizedCMA", "ng:ParametrizedCMA", {"popsize": 8}),
    ("h-cmaes", "cmaes", {"hierarchy": BLOCKS}),
    ("h-de", "de", {"hierarchy": BLOCKS}),
    ("h-pso", "pso", {"hierarchy": BLOCKS}),
    ("h-ng:TwoPointsDE", "ng:TwoPointsDE", {"hierarchy": BLOCKS}),
]
IDS = [c[0] for c in CASES]


def build(case: tuple[str, str, dict[str, Any]], **kw: Any) -> optimizers.Optimizer:
    _, name, opts = case
    return optimizers.make(name, **kw, **opts)


def unit_sphere(lower: np.ndarray, upper: np.ndarray):
    """Batched loss in [0, 1] on the box, minimum 0 off-centre."""
    c = lower + 0.3 * (upper - lower)

    def f(x: np.ndarray) -> np.ndarray:
        return np.mean(((x - c) / (upper - lower)) ** 2, axis=1)

    return f


def run(opt: optimizers.Optimizer, fun, *, n: int | None = None) -> list[np.ndarray]:
    asked = []
    while not opt.stop():
        x = opt.ask(n if n is None else min(n, opt.askable))
        asked.append(x)
        opt.tell(x, fun(x))
    return asked


def test_every_registry_name_is_covered():
    assert set(optimizers.names()) <= {c[1] for c in CASES}


@pytest.mark.parametrize("case", CASES, ids=IDS)
@pytest.mark.parametrize("n", [None, 3])
def test_shapes_bounds_and_exact_budget(case, n):
    lower = np.array([-1.0, -2.0, 0.0, 0.5, -0.1, -1, -1, -1, -3, 2])
    upper = np.array([1.0, 0.0, 3.0, 0.6, 0.1, 1, 1, 1, 3, 4])
    budget = 67  # not a multiple of any population size
    opt = build(case, lower=lower, upper=upper, budget=budget, rng=1)
    asked = run(opt, unit_sphere(lower, upper), n=n)
    x = np.concatenate(asked)
    assert all(a.dtype == np.float64 and a.ndim == 2 and a.shape[1] == D for a in asked)
    if n is not None:
        assert max(len(a) for a in asked) <= n
    assert np.all(x >= lower) and np.all(x <= upper)
    assert len(x) == budget == opt.evaluations == opt.result.evaluations
    assert opt.stop() == {"budget": budget}
    r = opt.result
    assert r.xbest.shape == (D,) and np.isfinite(r.fbest)
    assert r.fbest == pytest.approx(float(unit_sphere(lower, upper)(r.xbest[None])[0]))
    rec = opt.recommend()
    assert rec.shape == (D,) and np.all(rec >= lower) and np.all(rec <= upper)
    with pytest.raises(BudgetExhaustedError):
        opt.ask()


@pytest.mark.parametrize("case", CASES, ids=IDS)
def test_same_seed_same_run_and_global_state_untouched(case):
    f = unit_sphere(-np.ones(D), np.ones(D))
    state = np.random.get_state()  # noqa: NPY002 - checks that nobody touches it
    a = build(case, dim=D, budget=60, rng=7)
    b = build(case, dim=D, budget=60, rng=np.random.default_rng(7))
    xa, xb = run(a, f), run(b, f)
    assert all(np.array_equal(p, q) for p, q in zip(xa, xb, strict=True))
    assert a.result.fbest == b.result.fbest
    c = build(case, dim=D, budget=60, rng=8)
    assert not np.array_equal(np.concatenate(xa), np.concatenate(run(c, f)))
    after = np.random.get_state()  # noqa: NPY002
    assert all(np.array_equal(u, v) for u, v in zip(state[1:3], after[1:3], strict=True))


@pytest.mark.parametrize("case", CASES, ids=IDS)
def test_invalid_losses_are_worst_and_never_best(case):
    f = unit_sphere(-np.ones(D), np.ones(D))
    bad_rows = []
    counter = [0]

    def noisy(x):
        y = f(x)
        k = counter[0] + np.arange(len(x))
        counter[0] += len(x)
        y = np.where(k % 3 == 0, np.nan, y)
        y = np.where(k % 7 == 0, np.inf, y)
        y = np.where(k % 11 == 0, -np.inf, y)
        bad_rows.extend(x[~np.isfinite(y)])
        return y

    opt = build(case, dim=D, budget=66, rng=3)
    run(opt, noisy)
    r = opt.result
    assert np.isfinite(r.fbest)
    assert not any(np.array_equal(r.xbest, b) for b in bad_rows)
    assert np.all(np.isfinite(opt.recommend()))

    # nothing valid at all: fbest stays inf, xbest stays x0
    opt = build(case, dim=D, budget=40, rng=3)
    run(opt, lambda x: np.full(len(x), np.nan))
    assert opt.result.fbest == np.inf
    assert np.array_equal(opt.result.xbest, opt.x0)
    assert np.all(np.isfinite(opt.recommend()))


@pytest.mark.parametrize("case", CASES, ids=IDS)
def test_pickle_mid_run_continues_identically(case):
    f = unit_sphere(-np.ones(D), np.ones(D))
    a = build(case, dim=D, budget=70, rng=5)
    b = build(case, dim=D, budget=70, rng=5)
    for _ in range(3):
        x = b.ask()
        b.tell(x, f(x))
    x = b.ask()  # pickle with rows pending
    b = pickle.loads(pickle.dumps(b))
    b.tell(x, f(x))
    run(b, f)
    run(a, f)
    assert np.array_equal(a.result.xbest, b.result.xbest)
    assert a.result.fbest == b.result.fbest
    assert np.array_equal(a.recommend(), b.recommend())
    pickle.loads(pickle.dumps(a.result))


@pytest.mark.parametrize("case", CASES, ids=IDS)
def test_bad_input(case):
    opt = build(case, dim=D, budget=50, rng=0)
    x = opt.ask()
    with pytest.raises(ValueError, match="shape"):
        opt.tell(x[:, :-1], np.zeros(len(x)))
    with pytest.raises(ValueError, match="shape"):
        opt.tell(x, np.zeros(len(x) + 1))
    with pytest.raises(ValueError, match="never asked"):
        opt.tell(x + 1e-3, np.zeros(len(x)))
    with pytest.raises(ValueError, match="never asked"):
        opt.tell(np.concatenate([x, x[:1]]), np.zeros(len(x) + 1))
    with pytest.raises(ValueError, match="positive int"):
        opt.ask(0)
    opt.tell(x[::-1], np.linspace(0, 0.5, len(x)))  # any order is fine
    with pytest.raises(ValueError, match="never asked"):
        opt.tell(x, np.zeros(len(x)))  # told twice
    assert opt.evaluations == len(x)


def test_unknown_names_and_options():
    with pytest.raises(ValueError, match="cmaes"):
        optimizers.make("cmaas", dim=3, budget=10)
    with pytest.raises(ValueError, match="ng:TwoPointsDE"):
        optimizers.make("ng:TwoPointDE", dim=3, budget=10)
    with pytest.raises(ValueError, match="sigma0"):
        optimizers.make("cmaes", dim=3, budget=10, sigma=0.3)
    with pytest.raises(ValueError, match="accepts"):
        optimizers.make("pso", dim=3, budget=10, hierarchy=[[0], [1, 2]], inertia=3)
    with pytest.raises(ValueError, match="accepts: batch_size, boundary, sigma0, warm_start"):
        optimizers.make("ng:TwoPointsDE", dim=3, budget=10, popsize=4)
    with pytest.raises(ValueError, match="disjoint"):
        optimizers.make("cmaes", dim=3, budget=10, hierarchy=[[0, 1], [1, 2]])
    with pytest.raises(ValueError, match="budget"):
        optimizers.make("random", dim=3, budget=0)
    with pytest.raises(ValueError, match="x0"):
        optimizers.make("random", dim=3, budget=5, x0=[0, 0, 2])


def test_register_refuses_clash_and_accepts_new():
    with pytest.raises(ValueError, match="already registered"):
        optimizers.register("cmaes", APF)
    name = "test-apf-copy"
    if name not in optimizers.names():
        optimizers.register(name, APF)
    opt = optimizers.make(name, dim=2, budget=20, rng=0)
    assert isinstance(opt, APF)
    with pytest.raises(ValueError, match="already registered"):
        optimizers.register(APF)  # register(cls) reads cls.name
    with pytest.raises(ValueError, match="Optimizer subclass"):
        optimizers.register(lambda **kw: None)


@pytest.mark.slow
def test_nevergrad_names_are_those_that_build():
    listed = optimizers.names(nevergrad=True)
    assert "ng:CMA" in listed and "ng:NelderMead" in listed
    assert "ng:Chaining" not in listed  # a family that needs arguments


def test_generational_ask_cannot_span_generations():
    opt = optimizers.make("pso", dim=3, budget=100, rng=0)  # N = 10
    x = opt.ask(6)
    assert opt.askable == 4
    with pytest.raises(ValueError, match="at most 4"):
        opt.ask(5)
    y = opt.ask(4)
    with pytest.raises(ValueError, match="pending"):
        opt.ask(1)
    opt.tell(np.concatenate([y, x]), np.zeros(10))
    assert opt.askable == 10


# ---------------------------------------------------------------------------- convergence
C = np.random.default_rng(123).uniform(-0.5, 0.5, D)
W = 10.0 ** (6 * np.arange(D) / (D - 1))  # condition number 1e6


def sphere(x: np.ndarray) -> np.ndarray:
    return np.sum((x - C) ** 2, axis=1) / (D * 2.25)  # in [0, 1] on [-1, 1]^D


def ellipsoid(x: np.ndarray) -> np.ndarray:
    return ((x - C) ** 2) @ W / (W.sum() * 2.25)


BUDGET = 500  # the paper's smallest budget per frame
SEEDS = (0, 1, 2)
# The median loss must be <= 0.35 × random search's median. Both DE schemes with the paper's
# N = 10, CR = 0.9 converge prematurely on these 10-D functions (the population collapses within
# ~20 generations; DE/rand/1/bin is then no better than random search on the ellipsoid), so they
# are checked here with N = 20, and at the paper's defaults by test_de_paper_defaults below.
# ng:PSO is not asserted: nevergrad's PSO is no better than random search at this budget.
DE20 = {"popsize": 20, "n_placing": 10, "n_leading": 10, "n_correcting": 10}
OVERRIDE = {
    "de": ("de", "de", DE20),
    "h-de": ("h-de", "de", {"hierarchy": BLOCKS, **DE20}),
    "de-rand-1-bin": ("de-rand-1-bin", "de-rand-1-bin", {"popsize": 20}),
}
CONVERGENCE = [OVERRIDE.get(c[0], c) for c in CASES if c[0] not in ("ng:PSO", "random")]


def _median(case, fun) -> float:
    return float(
        np.median(
            [
                optimizers.minimize(fun, build(case, dim=D, budget=BUDGET, rng=s)).fbest
                for s in SEEDS
            ]
        )
    )


@pytest.fixture(scope="module")
def floors() -> dict[str, float]:
    case = ("random", "random", {})
    return {f.__name__: _median(case, f) for f in (sphere, ellipsoid)}


@pytest.mark.parametrize("fun", [sphere, ellipsoid], ids=["sphere", "ellipsoid"])
@pytest.mark.parametrize("case", CONVERGENCE, ids=[c[0] for c in CONVERGENCE])
def test_beats_random_search(case, fun, floors):
    med = _median(case, fun)
    assert med <= 0.35 * floors[fun.__name__], (med, floors)


def test_de_paper_defaults_beat_random_on_the_sphere(floors):
    assert _median(("de", "de", {}), sphere) <= 0.75 * floors["sphere"]


# ---------------------------------------------------------------------------- APF / PSO
def test_apf_beta_gives_target_survival_rate():
    rng = np.random.default_rng(0)
    for target in (0.5, 0.2, 0.8):
        e = -np.log1p(-rng.uniform(0, 0.9, 50))
        beta = find_beta(e, target)
        w = np.exp(-beta * (e - e.min()))
        assert survival_rate_of(w) == pytest.approx(target, abs=1e-6)

    opt = optimizers.make("apf", dim=D, budget=500, rng=0)
    assert opt.layer_sizes == (50,) * 10
    optimizers.minimize(sphere, opt)
    assert len(opt.betas) == 10 and all(b > 0 for b in opt.betas)
    assert survival_rate_of(opt.weights) == pytest.approx(0.5, abs=1e-6)
    assert opt.recommend() == pytest.approx(opt.weights @ opt.particles)


def test_apf_survival_rate_is_settable_and_budget_split_exact():
    opt = optimizers.make("apf", dim=3, budget=57, rng=0, layers=5)
    assert sum(opt.layer_sizes) == 57 and len(opt.layer_sizes) == 5
    opt.survival_rate = 0.3
    x = opt.ask()
    opt.tell(x, sphere(np.pad(x, ((0, 0), (0, D - 3)))))
    assert survival_rate_of(opt.weights) == pytest.approx(0.3, abs=1e-6)
    with pytest.raises(ValueError, match="survival_rate"):
        opt.survival_rate = 0.0
    y = opt.ask()
    with pytest.raises(ValueError, match="boltzmann"):
        opt.tell(y, np.full(len(y), 3.0))
    assert opt.pending == len(y)  # a refused tell changes nothing


def test_pso_inertia_follows_eq19():
    budget, n = 200, 10
    opt = optimizers.make("pso", dim=3, budget=budget, rng=0)
    optimizers.minimize(lambda x: np.sum(x**2, axis=1), opt)
    g_max = budget // n
    dc = np.log(10 * 2.0) / g_max
    expected = 2.0 / np.exp(dc * np.arange(g_max - 1))
    assert opt.inertia_history == pytest.approx(expected)
    assert opt.inertia_history == pytest.approx(inertia_schedule(2.0, g_max, g_max - 1))
    assert 2.0 / np.exp(dc * g_max) == pytest.approx(0.1)  # c reaches ln(10 ω_max): ω_min
    opt.inertia = 0.7
    assert opt.inertia == 0.7


# ---------------------------------------------------------------------------- hierarchical
def test_hierarchical_steps_split_and_knobs():
    opt = optimizers.make("cmaes", dim=D, budget=100, rng=0, hierarchy=BLOCKS)
    assert isinstance(opt, Hierarchical)
    assert opt.step_budgets == (33, 33, 34)
    opt.set_split([1, 3, 1])
    assert opt.step_budgets == (20, 60, 20)
    x = opt.ask()
    assert np.all(x[:, 3:] == 0.0)  # other DOF fixed at x0
    opt.tell(x, sphere(x))
    opt.set_share(0.75)  # step 1 not yet started: 75 % of the 80 uncommitted
    assert opt.step_budgets == (20, 60, 20)
    while opt.step == 0:
        x = opt.ask()
        opt.tell(x, sphere(x))
    best = opt.current
    x = opt.ask()
    assert np.all(x[:, :3] == best[:3]) and np.all(x[:, 6:] == 0.0)
    opt.tell(x, sphere(x))
    spent = opt.inner.evaluations
    opt.end_step()
    assert opt.step == 2 and opt.step_budgets == (20, spent, 80 - spent)
    optimizers.minimize(sphere, opt)
    assert opt.evaluations == 100 and [k for k, _, _ in opt.step_results] == [0, 1, 2]
    fs = [f for _, f, keep in opt.step_results if keep]
    assert fs == sorted(fs, reverse=True)  # kept steps never worsen the best
    assert opt.result.fbest == pytest.approx(float(sphere(opt.recommend()[None])[0]))


def test_apportion_is_exact():
    assert apportion(10, [1, 1, 1]) == [3, 3, 4]
    assert sum(apportion(997, [0.1, 0.5, 0.2, 0.2])) == 997


def test_hierarchical_with_a_callable_inner_and_entry_points(monkeypatch):
    def inner(**kw):
        return optimizers.make("random", **kw, batch_size=4)

    opt = Hierarchical(inner, [[0], [1, 2]], dim=3, budget=21, rng=0)
    optimizers.minimize(lambda x: np.sum(x**2, axis=1), opt)
    assert opt.evaluations == 21 and opt.step_budgets == (10, 11)

    import optimizers.registry as reg

    class EP:
        name, value = "third-party-random", "pkg:Cls"

        def load(self):
            from optimizers.random_search import RandomSearch

            return RandomSearch

    monkeypatch.setattr(reg, "_ENTRY_POINTS_LOADED", False)
    monkeypatch.setattr(
        reg, "entry_points", lambda group: [EP()] if group == reg.ENTRY_POINT_GROUP else []
    )
    monkeypatch.setattr(reg, "_REGISTRY", dict(reg._REGISTRY))
    assert "third-party-random" in optimizers.names()
    assert optimizers.make("third-party-random", dim=2, budget=3).budget == 3


def test_hierarchical_f0_guards_the_first_step() -> None:
    blocks = [[0, 1], [2, 3]]
    x0 = np.full(4, 0.5)
    sphere = lambda x: (x**2).sum(1)  # noqa: E731
    opt = optimizers.make("cmaes", dim=4, budget=40, rng=0, x0=x0, hierarchy=blocks, f0=-1.0)
    optimizers.minimize(sphere, opt)
    # nothing can beat a loss of -1 on the sphere: no step is kept, the estimate stays at x0
    np.testing.assert_array_equal(opt.recommend(), x0)
    assert [kept for _, _, kept in opt.step_results] == [False, False]
    free = optimizers.make("cmaes", dim=4, budget=40, rng=0, x0=x0, hierarchy=blocks)
    optimizers.minimize(sphere, free)
    assert free.step_results[0][2]
    assert sphere(free.recommend()[None])[0] < sphere(x0[None])[0]
    with pytest.raises(ValueError, match="only go with hierarchy"):
        optimizers.make("cmaes", dim=4, budget=40, f0=0.1)
    with pytest.raises(ValueError, match="finite"):
        optimizers.make("cmaes", dim=4, budget=40, hierarchy=blocks, f0=float("nan"))
