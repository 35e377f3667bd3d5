"""The CMA-ES adapter's shortcuts feed pycma the same numbers as pycma's own paths.

* ``_LinQuad`` maps a whole generation into the box as ``cma.BoundTransform`` maps each row;
* ``_StrategyCache`` copies strategies built with the same arguments and never serves one built
  with other arguments (dimension, box, step size, population size, options).
"""

from __future__ import annotations

import cma
import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

import optimizers.cmaes as cmaes_module
from optimizers.cmaes import CMAES, _LinQuad, _StrategyCache


@settings(max_examples=200, deadline=None)
@given(
    dim=st.integers(1, 12),
    seed=st.integers(0, 2**32 - 1),
    scale=st.floats(0.01, 100.0),
    spread=st.floats(0.1, 50.0),
)
def test_linquad_is_pycmas_bound_transform_row_by_row(dim, seed, scale, spread):
    rng = np.random.default_rng(seed)
    lower = -rng.uniform(0.1, 2.0, dim) * scale
    upper = rng.uniform(0.1, 2.0, dim) * scale
    bt = cma.BoundTransform([lower.tolist(), upper.tolist()])
    rows = rng.standard_normal((17, dim)) * spread * scale
    rows[0] = 0.0
    rows[1] = lower
    rows[2] = upper
    ours = _LinQuad(bt.bounds_tf, dim)(rows)
    theirs = np.array([bt.repair(r) for r in rows])
    assert ours.tobytes() == theirs.tobytes()
    assert np.all(ours >= lower) and np.all(ours <= upper)


def _rows(dim, sigma0, popsize, boundary, seed=0, generations=6):
    opt = CMAES(
        dim,
        lower=-np.ones(dim),
        upper=np.ones(dim),
        budget=10_000,
        rng=seed,
        x0=np.zeros(dim),
        sigma0=sigma0,
        popsize=popsize,
        boundary=boundary,
    )
    out = []
    for _ in range(generations):
        x = opt.ask()
        opt.tell(x, ((x - 0.3) ** 2).sum(axis=1))
        out.append(x)
    return np.concatenate(out)


def test_cache_never_serves_another_configuration(monkeypatch):
    configs = [
        (6, 0.1, None, "clip"),
        (9, 0.1, None, "clip"),
        (6, 1.0, None, "clip"),
        (6, 0.1, 8, "clip"),
        (6, 0.1, None, "none"),
    ]
    monkeypatch.setattr(cmaes_module, "_STRATEGIES", _StrategyCache(size=0))
    fresh = [_rows(*c) for c in configs]
    monkeypatch.setattr(cmaes_module, "_STRATEGIES", _StrategyCache())
    for _ in range(3):  # built, then copied from the cache, interleaved
        for config, want in zip(configs, fresh, strict=True):
            assert _rows(*config).tobytes() == want.tobytes()


def test_copies_draw_from_their_own_generator():
    a = _rows(6, 0.5, None, "clip", seed=1)
    b = _rows(6, 0.5, None, "clip", seed=2)
    assert _rows(6, 0.5, None, "clip", seed=1).tobytes() == a.tobytes()
    assert not np.array_equal(a, b)


def test_expert_bound_options_keep_pycmas_own_handler():
    opt = CMAES(
        3,
        lower=-np.ones(3),
        upper=np.ones(3),
        budget=50,
        rng=0,
        cma_options={"maxstd_boundrange": 0.25},
    )
    assert opt._repair is None
    assert isinstance(opt.es.boundary_handler, cma.BoundTransform)
