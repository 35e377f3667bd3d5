"""Regression: default options give the numbers the zoo gave before its contract options existed.

The numbers were recorded on the code before ``init`` / ``boundary`` / ``warm_start`` / knobs were
added (6-D sphere, budget 120, seed 3). Any change in the order or number of random draws, or in
the arithmetic, moves them by far more than the tolerance; the tolerance only absorbs last-digit
differences of linear algebra between machines (pycma's eigendecomposition).
"""

from __future__ import annotations

import numpy as np
import pytest

import optimizers

PINNED = [
    (
        "apf",
        {},
        0.004866949131743588,
        [-0.4964107865682471, -0.4129556889272471, 0.16398287590198335],
    ),
    (
        "psapf",
        {"partitions": [[0, 1], [2, 3, 4], [5]]},
        0.0031556771797028177,
        [-0.4052172555253337, -0.09995612664902544, -0.1503680145854039],
    ),
    (
        "cmaes",
        {},
        0.00301293479055015,
        [-0.2899456702936415, -0.17449173342547614, -0.04693058845613227],
    ),
    (
        "de",
        {},
        0.022282010853339754,
        [0.08024100229673495, -0.13274035597893663, 0.32724067385241484],
    ),
    (
        "de-rand-1-bin",
        {},
        0.009322451780984843,
        [-0.3440956952018854, -0.1510622232640328, 0.16020457661953108],
    ),
    (
        "pso",
        {},
        0.0010111351417953637,
        [-0.3825530614772705, -0.1006678576538427, 0.010606769702079681],
    ),
    (
        "random",
        {},
        0.01560496927312903,
        [-0.015270064461419652, 0.14822522217097278, -0.3065458580730067],
    ),
    (
        "cmaes",
        {"hierarchy": [[0, 1], [2, 3], [4, 5]]},
        0.0002400734393191503,
        [-0.3735365086516436, -0.17048548773868022, -0.06474375197949461],
    ),
    (
        "pso",
        {"hierarchy": [[0, 1], [2, 3, 4], [5]], "f0": 0.02},
        0.0016175224007821001,
        [-0.3637573513308826, -0.31799715129414063, 0.07650575578309116],
    ),
    (
        "de",
        {"spread0": 0.3},
        0.0006018524334756216,
        [-0.3811296159576171, -0.1539940955981501, 0.022524925131016522],
    ),
    (
        "pso",
        {"spread0": 0.3},
        0.0015317826300811,
        [-0.3778406397654706, -0.18410576945435558, -0.10859355750691209],
    ),
]


def _sphere(x: np.ndarray) -> np.ndarray:
    c = np.linspace(-0.4, 0.5, x.shape[1])
    return np.mean(((x - c) / 2) ** 2, axis=1)


@pytest.mark.parametrize(
    ("name", "options", "fbest", "head"), PINNED, ids=[f"{p[0]}-{i}" for i, p in enumerate(PINNED)]
)
def test_default_options_reproduce_the_recorded_runs(name, options, fbest, head):
    opt = optimizers.make(name, dim=6, budget=120, rng=3, **options)
    optimizers.minimize(_sphere, opt)
    assert opt.result.fbest == pytest.approx(fbest, rel=1e-9, abs=0)
    np.testing.assert_allclose(opt.recommend()[:3], head, rtol=1e-9, atol=1e-12)
