"""Options of the zoo's ask/tell contract: boundary, initial distribution, mean(), the hierarchy's rules."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import optimizers
from optimizers.space import reflect

BUILTIN = ["apf", "psapf", "cmaes", "de", "de-rand-1-bin", "pso", "random"]
LOWER = np.array([-1.0, 0.0, 2.0, -3.0])
UPPER = np.array([1.0, 0.5, 4.0, 3.0])


def sphere(x: np.ndarray) -> np.ndarray:
    return np.mean(((x - 0.2) / 8.0) ** 2, axis=1)


def run(opt: optimizers.Optimizer, fun=sphere) -> np.ndarray:
    rows = []
    while not opt.stop():
        x = opt.ask()
        rows.append(x)
        opt.tell(x, fun(x))
    return np.concatenate(rows)


@given(
    x=st.lists(st.floats(-50, 50), min_size=4, max_size=4),
)
@settings(max_examples=200, deadline=None)
def test_reflect_lands_inside_and_mirrors(x):
    a = np.array(x)[None, :]
    y = reflect(a, LOWER, UPPER)[0]
    assert np.all(y >= LOWER) and np.all(y <= UPPER)
    inside = (a[0] >= LOWER) & (a[0] <= UPPER)
    np.testing.assert_array_equal(y[inside], a[0][inside])
    # mirroring is an isometry of each period: reflecting the mirror image gives it back
    np.testing.assert_array_equal(reflect(y[None], LOWER, UPPER)[0], y)


def test_reflect_one_wall_and_two_walls():
    lo, hi = np.zeros(1), np.ones(1)
    assert reflect(np.array([[-0.25]]), lo, hi)[0, 0] == pytest.approx(0.25)
    assert reflect(np.array([[1.25]]), lo, hi)[0, 0] == pytest.approx(0.75)
    assert reflect(np.array([[2.25]]), lo, hi)[0, 0] == pytest.approx(0.25)  # twice


@pytest.mark.parametrize("name", BUILTIN)
@pytest.mark.parametrize("boundary", ["clip", "reflect"])
def test_bounded_rows_stay_in_the_box(name, boundary):
    opt = optimizers.make(name, lower=LOWER, upper=UPPER, budget=80, rng=2, boundary=boundary)
    x = run(opt)
    assert np.all(x >= LOWER) and np.all(x <= UPPER)
    assert opt.boundary == boundary


@pytest.mark.parametrize(
    ("name", "options"),
    [
        ("cmaes", {"sigma0": 3.0}),
        ("de", {"spread0": 3.0}),
        ("pso", {"spread0": 3.0}),
        ("apf", {"spread0": 3.0, "weighting": "boltzmann"}),
        ("random", {"spread0": 3.0, "init": "gaussian"}),
    ],
)
def test_boundary_none_leaves_rows_unbounded(name, options):
    opt = optimizers.make(
        name, lower=LOWER, upper=UPPER, budget=60, rng=0, boundary="none", **options
    )
    x = run(opt)
    assert np.any((x < LOWER) | (x > UPPER))
    if name == "cmaes":
        assert opt.es.opts["bounds"] == [None, None]  # pycma runs without bounds


def test_boundary_is_validated():
    with pytest.raises(ValueError, match="boundary"):
        optimizers.make("de", dim=3, budget=10, boundary="wrap")


@pytest.mark.parametrize("name", ["de", "de-rand-1-bin", "pso"])
def test_uniform_init_with_a_spread_stays_in_the_spread_and_the_box(name):
    x0 = np.array([0.9, 0.25, 3.0, 0.0])
    opt = optimizers.make(
        name, lower=LOWER, upper=UPPER, budget=40, rng=1, x0=x0, init="uniform", spread0=0.2
    )
    first = opt.ask()
    h = 0.5 * (UPPER - LOWER)
    assert np.all(first >= np.maximum(LOWER, x0 - 0.2 * h))
    assert np.all(first <= np.minimum(UPPER, x0 + 0.2 * h))
    assert np.all(first[:, 0] >= 0.9 - 0.2)  # intersected with the box: upper wall at 1.0


@pytest.mark.parametrize("name", ["apf", "psapf"])
def test_apf_uniform_first_layer(name):
    x0 = np.array([0.0, 0.25, 3.0, 0.0])
    opt = optimizers.make(
        name, lower=LOWER, upper=UPPER, budget=100, rng=1, x0=x0, init="uniform", spread0=0.1
    )
    first = opt.ask()
    h = 0.5 * (UPPER - LOWER)
    assert np.all(np.abs(first - x0) <= 0.1 * h + 1e-12)
    assert np.std(first[:, 0]) > 0.01


def test_default_initial_distributions_are_todays():
    # DE / PSO: uniform over the whole box without spread0, Gaussian with it
    assert optimizers.make("de", dim=3, budget=10).init == "uniform"
    assert optimizers.make("pso", dim=3, budget=10, spread0=0.3).init == "gaussian"
    assert optimizers.make("apf", dim=3, budget=10).init == "gaussian"
    with pytest.raises(ValueError, match=r"uniform.*not meaningful"):
        optimizers.make("cmaes", dim=3, budget=10, init="uniform")
    with pytest.raises(ValueError, match="needs spread0"):
        optimizers.make("pso", dim=3, budget=10, init="gaussian")
    with pytest.raises(ValueError, match="not both"):
        optimizers.make("cmaes", dim=3, budget=10, sigma0=0.3, spread0=0.3)
    a = optimizers.make("cmaes", dim=3, budget=30, rng=4, spread0=0.3)
    b = optimizers.make("cmaes", dim=3, budget=30, rng=4, sigma0=0.3)
    np.testing.assert_array_equal(run(a), run(b))


def test_mean_is_the_search_distributions_centre():
    cma = optimizers.make("cmaes", dim=4, budget=40, rng=0)
    run(cma)
    np.testing.assert_allclose(cma.mean(), np.clip(cma.es.mean, -1, 1))
    de = optimizers.make("de", dim=4, budget=40, rng=0)
    run(de)
    np.testing.assert_allclose(de.mean(), de.population.mean(axis=0))
    pso = optimizers.make("pso", dim=4, budget=40, rng=0)
    run(pso)
    np.testing.assert_allclose(pso.mean(), pso.population.mean(axis=0))
    apf = optimizers.make("apf", dim=4, budget=40, rng=0)
    assert np.array_equal(apf.mean(), apf.x0)
    run(apf)
    np.testing.assert_allclose(apf.mean(), apf.weights @ apf.particles)
    rs = optimizers.make("random", dim=4, budget=40, rng=0)
    run(rs)
    np.testing.assert_array_equal(rs.mean(), rs.result.xbest)


def flat(x: np.ndarray) -> np.ndarray:
    return np.full(x.shape[0], 0.5)


BLOCKS = [[0, 1], [2, 3], [4, 5]]


def test_keep_rules_on_a_flat_loss():
    x0 = np.full(6, 0.1)
    kept = {}
    for keep in ("if_not_worse", "if_better", "always"):
        opt = optimizers.make(
            "pso", dim=6, budget=90, rng=0, x0=x0, hierarchy=BLOCKS, f0=0.5, keep=keep
        )
        run(opt, flat)
        kept[keep] = [k for _, _, k in opt.step_results]
    assert kept["if_not_worse"] == [True, True, True]  # 0.5 <= 0.5
    assert kept["if_better"] == [False, False, False]  # 0.5 < 0.5 is false
    assert kept["always"] == [True, True, True]
    with pytest.raises(ValueError, match="keep"):
        optimizers.make("pso", dim=6, budget=90, hierarchy=BLOCKS, keep="sometimes")
    with pytest.raises(ValueError, match="only go with hierarchy"):
        optimizers.make("pso", dim=6, budget=90, keep="always")


def test_step_estimate_mean_inserts_the_inner_mean():
    opt = optimizers.make(
        "cmaes", dim=6, budget=90, rng=0, hierarchy=BLOCKS, keep="always", step_estimate="mean"
    )
    finals = []
    while not opt.stop():
        x = opt.ask()
        inner, step = opt.inner, opt.step
        if opt.inner is not None and opt.inner.mean().shape:
            np.testing.assert_allclose(opt.mean()[BLOCKS[step]], inner.mean())
        opt.tell(x, sphere(x))
        if opt.step != step:
            finals.append((step, inner.mean()))
    for step, m in finals:
        np.testing.assert_allclose(opt.recommend()[BLOCKS[step]], m)


def test_split_dof_and_adaptive():
    blocks = [[0], [1, 2, 3], [4, 5]]
    opt = optimizers.make("pso", dim=6, budget=60, hierarchy=blocks, split="dof")
    assert opt.step_budgets == (10, 30, 20)
    ada = optimizers.make(
        "pso", dim=6, budget=300, rng=0, hierarchy=BLOCKS, split="adaptive", patience=3
    )
    run(ada, flat)  # nothing ever improves: each early step stagnates after its first gens
    spent = ada.step_budgets
    assert sum(spent) == 300 and ada.evaluations == 300
    assert spent[0] == 10 * (1 + 3)  # first generation sets the best, 3 stagnant ones end it
    assert spent[1] == 40 and spent[2] == 300 - 80
    even = optimizers.make("pso", dim=6, budget=300, rng=0, hierarchy=BLOCKS)
    run(even, flat)
    assert even.step_budgets == (100, 100, 100)
    with pytest.raises(ValueError, match="split"):
        optimizers.make("pso", dim=6, budget=60, hierarchy=blocks, split="random")


def test_hierarchical_boundary_none_reaches_the_inner():
    opt = optimizers.make(
        "de", dim=4, budget=60, rng=0, hierarchy=[[0, 1], [2, 3]], boundary="none", spread0=3.0
    )
    x = run(opt)
    assert np.any(np.abs(x) > 1)
    assert opt.boundary == "none"


def test_house_imports_run_one_way_and_never_into_mocap_gym():
    import ast
    import pathlib
    import subprocess
    import sys

    root = pathlib.Path(optimizers.__file__).parent
    imports = {}
    for path in root.glob("*.py"):
        mods = set()
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom) and node.module:
                mods.add(node.module)
            elif isinstance(node, ast.Import):
                mods.update(a.name for a in node.names)
        imports[path.stem] = {m for m in mods if m.startswith(("optimizers", "mocap_gym"))}
    assert not any(m.startswith("mocap_gym") for ms in imports.values() for m in ms)
    assert "optimizers.registry" not in imports["hierarchical"]
    assert "optimizers.psapf" not in imports["hierarchical"]
    code = "import sys, optimizers; print(any(m.startswith('mocap_gym') for m in sys.modules))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


def test_psapf_is_apf_with_partitions():
    from optimizers.apf import APF
    from optimizers.psapf import PSAPF, as_blocks

    assert issubclass(PSAPF, APF) and as_blocks is optimizers.as_blocks
    a = optimizers.make("apf", dim=4, budget=60, rng=3)
    p = optimizers.make("psapf", dim=4, budget=60, rng=3)
    np.testing.assert_array_equal(run(a), run(p))  # one partition: the same filter


@pytest.mark.filterwarnings("ignore:Underlying optimizer has already converged")
def test_sequential_nevergrad_optimizers_run_with_batch_one():
    opt = optimizers.make("ng:NelderMead", dim=3, budget=20, rng=0)
    assert opt.sequential and opt.batch_size == 1
    x = opt.ask()
    assert x.shape == (1, 3) and opt.askable == 0
    with pytest.raises(ValueError, match="1 pending rows are told"):
        opt.ask(1)
    opt.tell(x, sphere(x))
    run(opt)
    assert opt.evaluations == 20
    h = optimizers.make("ng:NelderMead", dim=4, budget=30, rng=0, hierarchy=[[0, 1], [2, 3]])
    run(h)
    assert h.evaluations == 30


def test_a_failure_inside_nevergrad_is_a_named_error():
    from optimizers.nevergrad_adapter import NevergradError

    opt = optimizers.make("ng:TwoPointsDE", dim=3, budget=20, rng=0)

    def broken_ask():
        raise TypeError("only 0-dimensional arrays can be converted to Python scalars")

    opt.ng_optimizer.ask = broken_ask
    with pytest.raises(NevergradError, match=r"ng:TwoPointsDE failed inside nevergrad.*0-dim"):
        opt.ask()
    with pytest.raises(ValueError, match="ng:ParametrizedCMA failed inside nevergrad"):
        optimizers.make("ng:ParametrizedCMA", dim=3, budget=20, popsize="many")
