"""Bad input to the zoo gets a ValueError: options, boxes, losses, rows, knobs (hypothesis)."""

from __future__ import annotations

import inspect

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import optimizers

BUILTIN = optimizers.names()
D = 3

# every option of every built-in optimizer, by kind (the test below checks the table is complete)
INT_OPTIONS = {
    "popsize",
    "layers",
    "particles",
    "batch_size",
    "n_placing",
    "n_leading",
    "n_correcting",
    "moment_dim",
}
REAL_OPTIONS = {
    "F",
    "CR",
    "phi1",
    "phi2",
    "w_max",
    "w_min",
    "vmax",
    "survival_rate",
    "noise_scale",
    "min_spread",
    "alpha_sigma",
    "moment_origin",
    "moment_unit",
}
SPREAD_OPTIONS = {"sigma0", "spread0"}
CHOICE_OPTIONS = {
    "init",
    "boundary",
    "weighting",
    "beta_rule",
    "diffusion",
    "crossover",
    "replacement",
    "last_generation",
    "mating",
}
#: every value some choice option takes (a random string that happens to be one is skipped)
VALID_CHOICES = (
    *("uniform", "gaussian", "clip", "reflect", "none", "power", "boltzmann"),
    *("exact", "lagged_search", "covariance", "capped_moments", "binomial", "exponential"),
    *("not_worse", "better", "keep", "discard", "rank", "nass"),
)
OTHER_OPTIONS = {"partitions", "cma_options", "warm_start"}

not_a_number = st.one_of(
    st.none(),
    st.booleans(),
    st.text(max_size=4),
    st.complex_numbers(allow_nan=False, allow_infinity=False).filter(lambda z: z.imag != 0),
    st.just(object()),
    st.just([1, 2]),
    st.just({"a": 1}),
)
non_finite = st.sampled_from([float("nan"), float("inf"), -float("inf")])


def test_the_option_table_covers_every_builtin_option():
    known = INT_OPTIONS | REAL_OPTIONS | SPREAD_OPTIONS | CHOICE_OPTIONS | OTHER_OPTIONS
    for name in BUILTIN:
        assert set(optimizers.options_of(name)) <= known, name


def _default_is_none(name: str, option: str) -> bool:
    """Whether ``option`` of ``name`` defaults to None (then None is a valid value)."""
    factory, _ = optimizers.registry._resolve(name)
    for klass in factory.__mro__:
        p = (
            inspect.signature(klass.__init__).parameters.get(option)
            if "__init__" in vars(klass)
            else None
        )
        if p is not None:
            return p.default is None
    return False


def _options(kind: set[str]) -> list[tuple[str, str]]:
    return [(n, o) for n in BUILTIN for o in sorted(set(optimizers.options_of(n)) & kind)]


@pytest.mark.parametrize(("name", "option"), _options(INT_OPTIONS))
@given(value=st.one_of(not_a_number, non_finite, st.floats(allow_nan=False)))
@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
def test_int_options_refuse_non_ints(name, option, value):
    if value is None and _default_is_none(name, option):
        return
    with pytest.raises(ValueError, match=option):
        optimizers.make(name, dim=D, budget=100, **{option: value})


@pytest.mark.parametrize(("name", "option"), _options(REAL_OPTIONS | SPREAD_OPTIONS))
@given(value=st.one_of(not_a_number, non_finite))
@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
def test_real_options_refuse_non_reals_and_non_finite(name, option, value):
    if value is None and _default_is_none(name, option):
        return  # e.g. spread0=None: the whole box; sigma0=None: the default 0.5
    with pytest.raises(ValueError, match=option):
        optimizers.make(name, dim=D, budget=100, **{option: value})


@pytest.mark.parametrize(("name", "option"), _options(CHOICE_OPTIONS))
@given(value=st.one_of(not_a_number, st.text(min_size=1, max_size=6)))
@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
def test_choice_options_refuse_other_values(name, option, value):
    if value is None and _default_is_none(name, option):
        return  # init=None: the algorithm's default
    if value in VALID_CHOICES:
        return
    with pytest.raises(ValueError, match=option):
        optimizers.make(name, dim=D, budget=100, **{option: value})


@pytest.mark.parametrize("name", BUILTIN)
@given(
    key=st.sampled_from(["dim", "budget"]),
    value=st.one_of(not_a_number, non_finite, st.floats(allow_nan=False), st.integers(-5, 0)),
)
@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow])
def test_dim_and_budget_must_be_positive_ints(name, key, value):
    if key == "dim" and value is None:
        return  # dim=None needs lower/upper: also a ValueError, tested below
    kw = {"dim": D, "budget": 100, key: value}
    with pytest.raises(ValueError, match=key):
        optimizers.make(name, **kw)


@pytest.mark.parametrize("name", BUILTIN)
@given(
    key=st.sampled_from(["lower", "upper", "x0"]),
    value=st.one_of(
        st.text(max_size=3),
        st.just([1j, 0, 0]),
        st.just([True, False, True]),
        st.just([float("nan"), 0.0, 0.0]),
        st.just([0.0, float("inf"), 0.0]),
        st.just([object(), 0, 0]),
        st.just([0.0, 0.0]),
    ),
)
@settings(max_examples=20, deadline=None, suppress_health_check=[HealthCheck.too_slow])
def test_box_and_start_refuse_non_reals(name, key, value):
    kw = {"lower": [-1.0] * D, "upper": [1.0] * D, "budget": 100, key: value}
    with pytest.raises(ValueError, match=f"{key}|lower and upper"):
        optimizers.make(name, **kw)


def test_rng_and_missing_box():
    with pytest.raises(ValueError, match="rng"):
        optimizers.make("de", dim=D, budget=10, rng="seed")
    with pytest.raises(ValueError, match="rng"):
        optimizers.make("de", dim=D, budget=10, rng=1.5)
    with pytest.raises(ValueError, match="dim"):
        optimizers.make("de", budget=10)


@pytest.mark.parametrize("name", [*BUILTIN, "h-cmaes"])
@given(
    bad=st.one_of(
        st.none(),
        st.text(max_size=3),
        st.just("abc"),
        st.lists(
            st.one_of(st.none(), st.text(max_size=2), st.just(1j), st.just(object())), min_size=1
        ),
        st.complex_numbers(allow_nan=False).filter(lambda z: z.imag != 0),
        st.just([True]),
    )
)
@settings(max_examples=20, deadline=None, suppress_health_check=[HealthCheck.too_slow])
def test_losses_that_are_not_real_numbers_are_refused_and_change_nothing(name, bad):
    kw = {"hierarchy": [[0], [1, 2]]} if name == "h-cmaes" else {}
    opt = optimizers.make("cmaes" if name == "h-cmaes" else name, dim=D, budget=30, rng=0, **kw)
    x = opt.ask()
    losses = bad
    if isinstance(bad, list):
        losses = (bad * x.shape[0])[: x.shape[0]]
    with pytest.raises(ValueError, match="losses"):
        opt.tell(x, losses)
    assert opt.pending == x.shape[0] and opt.evaluations == 0
    opt.tell(x, np.full(x.shape[0], 0.5))  # the same rows are still tellable
    assert opt.evaluations == x.shape[0]


@pytest.mark.parametrize("name", BUILTIN)
def test_rows_and_n_that_are_not_numbers_are_refused(name):
    opt = optimizers.make(name, dim=D, budget=30, rng=0)
    for n in (2.5, True, "3", 1j, float("nan")):
        with pytest.raises(ValueError, match="n must be"):
            opt.ask(n)
    x = opt.ask()
    for rows in (x.astype(complex) + 1j, x.astype(str), [[object()] * D] * len(x)):
        with pytest.raises(ValueError, match="x must be"):
            opt.tell(rows, np.zeros(len(x)))


@given(
    value=st.one_of(not_a_number, non_finite),
    what=st.sampled_from(["f0", "fraction", "split", "patience", "keep", "step_estimate"]),
)
@settings(max_examples=40, deadline=None)
def test_hierarchical_options_are_validated(value, what):
    blocks = [[0], [1, 2]]
    if what == "fraction":
        opt = optimizers.make("pso", dim=D, budget=40, hierarchy=blocks)
        with pytest.raises(ValueError, match="fraction"):
            opt.set_share(value)
        return
    if value is None:
        return  # None is each option's default
    if what == "split" and value in ([1, 2],):
        return
    with pytest.raises(ValueError, match=what.split("_")[0]):
        optimizers.make("pso", dim=D, budget=40, hierarchy=blocks, **{what: value})


@pytest.mark.parametrize(
    ("name", "attr"),
    [("cmaes", "sigma"), ("pso", "inertia"), ("de", "F"), ("de", "CR"), ("apf", "survival_rate")],
)
def test_settable_attributes_refuse_non_reals(name, attr):
    opt = optimizers.make(name, dim=D, budget=30, rng=0)
    for bad in ("0.5", None, 1j, True, float("nan"), float("inf"), object()):
        with pytest.raises(ValueError, match=attr):
            setattr(opt, attr, bad)


def test_nevergrad_options_are_validated():
    for bad in (2.5, True, "1", float("inf")):
        with pytest.raises(ValueError, match="batch_size"):
            optimizers.make("ng:TwoPointsDE", dim=D, budget=10, batch_size=bad)
    with pytest.raises(ValueError, match="sigma0"):
        optimizers.make("ng:TwoPointsDE", dim=D, budget=10, sigma0=float("nan"))
    with pytest.raises(ValueError, match="sequential"):
        optimizers.make("ng:NelderMead", dim=D, budget=10, batch_size=4)
