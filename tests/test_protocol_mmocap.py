"""`mmocap` as the authors' code runs (issue 21): each point of ``docs/protocols.md`` shown by
its behaviour, the variants' bad input, and `paper` / `fair` left as they were."""

from __future__ import annotations

import hashlib
import json

import numpy as np
import pytest

import optimizers
from mocap_gym.body.layouts import MMOCAP_PSAPF_PARTITIONS, get_layout, partition_blocks
from mocap_gym.problem import (
    FrameSolver,
    Protocol,
    SearchRules,
    frame_rng,
    get_protocol,
    sequence_problem,
)
from mocap_gym.tracking.tracker import track
from optimizers.apf import lagged_beta_search, survival_rate_of
from optimizers.de import _exponential_mask, _pick_assortative

NEVER_DIFFUSED = ("LHip", "RHip", "LWrist", "RWrist", "LAnkle", "RAnkle")


def _frames(toy_sequence, algorithm, budget, n_frames, protocol="mmocap"):
    """(problem, optimizer, estimate) of each frame, chained as the tracker chains them."""
    sp = sequence_problem(toy_sequence, protocol)
    solver = FrameSolver(sp, algorithm, budget, protocol)
    start, out = toy_sequence.initial_pose.copy(), []
    for t in range(n_frames):
        problem, opt = solver.begin(t, start, frame_rng(0, t))
        solver.run(problem, opt)
        est, _ = solver.end(problem, opt)
        out.append((problem, opt, est))
        start = est
    return solver, out


# ----------------------------------------------------------------------------- PSAPF partitions
def test_mmocap_psapf_never_changes_hips_wrists_and_ankles(toy_sequence):
    """psapf.cpp anneals six partitions, the left arm twice, and none holds a hip, wrist or
    ankle: those angles stay at the start pose's, frame after frame."""
    solver, frames = _frames(toy_sequence, "psapf", 240, 3)
    lay = solver.sp.layout
    blocks = [np.asarray(b) for b in solver.options["partitions"]]
    assert len(blocks) == 6 and np.array_equal(blocks[1], blocks[3])  # the left arm again
    frozen = np.array([j in NEVER_DIFFUSED for j, _ in lay.dofs])
    assert frozen.sum() == 14  # of the 39: 3 + 3 hip, 2 + 2 wrist and 2 + 2 ankle angles
    assert not np.isin(np.flatnonzero(frozen), np.concatenate(blocks)).any()
    moved = np.zeros(lay.dim, dtype=bool)
    for _, _, est in frames:
        x = lay.from_full(est)
        np.testing.assert_allclose(
            x[frozen], lay.from_full(toy_sequence.initial_pose)[frozen], atol=1e-9
        )
        moved |= np.abs(x - lay.from_full(toy_sequence.initial_pose)) > 1e-6
    assert moved[~frozen].sum() > 20  # the others do move
    # under paper (the six blocks of the hierarchy) the hips move
    paper = track(toy_sequence, "psapf", protocol="paper", budget=240, frames=range(1))
    hips = [i for i, (j, _) in enumerate(lay.dofs) if j in ("LHip", "RHip")]
    assert (
        np.abs(
            lay.from_full(paper.poses[0])[hips] - lay.from_full(toy_sequence.initial_pose)[hips]
        ).max()
        > 1e-3
    )


def test_partition_blocks_repeat_and_skip():
    lay = get_layout("28")
    blocks = partition_blocks(lay, MMOCAP_PSAPF_PARTITIONS)
    assert np.array_equal(blocks[1], blocks[3])
    assert len(np.unique(np.concatenate(blocks))) < lay.dim  # hips are in none
    with pytest.raises(ValueError, match="unknown joints"):
        partition_blocks(lay, (("x", ("Elbow",)),))


# ----------------------------------------------------------------------------- APF annealing
def _brute_lagged(e, beta, target):
    """annealedpfparallel.cpp getOptimalExp, written again as plainly as it reads."""

    def sr(b):
        w = np.exp(-b * (e - e.min()))
        return survival_rate_of(w)

    up, first = abs(sr(beta + 10) - target), abs(sr(beta) - target)
    if first < up:
        return beta
    cur = best = beta + 10
    err, sign, inc, n = up, 1, 10.0, 0
    while err > 0.1 and n < 50:
        cur += sign * inc
        m = abs(sr(cur) - target)
        if m > err:
            sign, inc = -sign, inc / 2
        elif m < err:
            err, best = m, cur
        n += 1
    return best


@pytest.mark.parametrize("seed", range(5))
def test_lagged_beta_search_is_the_codes_step_search(seed):
    rng = np.random.default_rng(seed)
    e = -np.log1p(-rng.uniform(0.01, 0.05, 40))  # XOR-like losses: nearly flat weights at β=1
    for beta in (1.0, 37.0, 400.0):
        assert lagged_beta_search(e, beta, 0.5) == pytest.approx(_brute_lagged(e, beta, 0.5))
    b = lagged_beta_search(e, 1.0, 0.5)
    assert b > 1.0  # β = 1 keeps about every particle: the search climbs
    # flat weights: every β misses alike; a tie goes up a step, as in the code
    flat = np.zeros(10)
    assert lagged_beta_search(flat, 3.0, 0.5) == _brute_lagged(flat, 3.0, 0.5) == 13.0


def test_apf_lagged_search_uses_beta_one_first_then_the_previous_layers_fit():
    f = lambda x: np.clip(0.02 + 0.01 * (x**2).sum(axis=1), 0, 1)  # noqa: E731
    opt = optimizers.make(
        "psapf",
        dim=4,
        budget=120,
        rng=1,
        layers=5,
        partitions=[[0, 1], [2, 3]],
        beta_rule="lagged_search",
    )
    energies = []
    while not opt.stop():
        x = opt.ask()
        losses = f(x)
        energies.append(-np.log1p(-losses))
        opt.tell(x, losses)
    betas = opt.betas
    assert betas[0] == 1.0 and betas[5] == 1.0  # each partition's first layer
    for k in (1, 2, 3, 4, 6, 7, 8, 9):
        assert betas[k] == pytest.approx(lagged_beta_search(energies[k - 1], betas[k - 1], 0.5))


def test_capped_moments_diffusion_is_the_codes_variance_as_a_std():
    """After layer 0 a coordinate far from zero is diffused by the cap (the first-layer noise),
    one at zero by about 10·E[a²]/D: almost nothing."""
    spread0 = np.array([0.2, 0.2])
    opt = optimizers.make(
        "apf",
        dim=2,
        budget=2000,
        rng=0,
        layers=2,
        spread0=spread0,
        boundary="none",
        lower=-np.ones(2),
        upper=np.ones(2),
        diffusion="capped_moments",
        moment_origin=[-50.0, 0.0],
        moment_unit=0.05,
        moment_dim=51,
    )
    x = opt.ask()
    opt.tell(x, np.full(len(x), 0.01))  # flat: the resampling keeps the cloud as it is
    y = opt.ask()
    p, w = opt.particles, opt.weights
    a = 0.05 * (p - np.array([-50.0, 0.0]))
    want = np.clip(10 * (w @ a**2) / 51 - ((w @ a) / 51) ** 2, 0, 0.2 * 0.05) / 0.05
    assert want[0] == pytest.approx(0.2)  # 2.5 units from zero: the cap
    assert want[1] < 1e-3  # at zero: 10 E[a²] / D, about 0.2 % of the cap
    np.testing.assert_allclose(opt._moment_std(p, np.ones(len(p)), np.arange(2)), want, rtol=0.05)
    # the second layer's cloud: the resampled first one plus that std
    assert np.std(y[:, 0]) == pytest.approx(np.hypot(np.std(x[:, 0]), 0.2), rel=0.1)
    assert np.std(y[:, 1]) == pytest.approx(np.std(x[:, 1]), rel=0.1)


def test_mmocap_apf_gets_the_zero_pose_and_the_codes_units(toy_sequence):
    sp = sequence_problem(toy_sequence, "mmocap")
    solver = FrameSolver(sp, "apf", 100, "mmocap")
    assert solver.options["beta_rule"] == "lagged_search"
    assert solver.options["moment_dim"] == 51
    problem, _ = solver.begin(0, toy_sequence.initial_pose, frame_rng(0, 0))
    extra = solver._frame_options(problem)
    lay = sp.layout
    np.testing.assert_allclose(
        problem.to_full((extra["moment_origin"])[None])[0][lay.index], 0.0, atol=1e-9
    )
    assert set(extra["moment_unit"].tolist()) == {0.05}  # 0.05 rad, 50 mm = 0.05 m


# ----------------------------------------------------------------------------- DE
def test_exponential_crossover_changes_about_nine_of_39():
    rng = np.random.default_rng(0)
    m = _exponential_mask(rng, 20000, 39, 0.9)
    counts = m.sum(axis=1)
    assert counts.mean() == pytest.approx(0.9 * (1 - 0.9**39) / 0.1, rel=0.03)  # ≈ 8.9
    assert (counts == 0).mean() == pytest.approx(0.1, abs=0.01)
    # the copied coordinates are one cyclic run
    rows = m[counts > 1]
    assert np.all(
        (np.diff(rows.astype(int), axis=1) == 1).sum(axis=1) + rows[:, 0] * (1 - rows[:, -1]) <= 1
    )

    # through the optimizer: binomial (default) changes about 35 of 39
    def changed(**kw):
        opt = optimizers.make("de", dim=39, budget=400, rng=1, **kw)
        x = opt.ask()
        opt.tell(x, np.arange(10.0))
        pop, n = opt.population, []
        for _ in range(20):
            y = opt.ask()
            n += (y != pop).sum(axis=1).tolist()
            opt.tell(y, np.full(10, 100.0))  # all worse: the population stays
        return np.mean(n)

    assert changed() > 30 and changed(crossover="exponential") < 12


def test_nass_mating_picks_by_l1_among_nass_drawn():
    pool = np.ones((1, 4), dtype=bool)
    # L1 and L2 disagree: member 0 is closer in L2, member 1 in L1
    dist_l1 = np.array([[2.0, 1.8, 5.0, 9.0]])
    rng = np.random.default_rng(0)
    assert _pick_assortative(pool, np.array([4]), dist_l1, rng)[0] == 1  # all drawn: closest
    assert _pick_assortative(pool, np.array([-4]), dist_l1, rng)[0] == 3  # farthest
    picks = {int(_pick_assortative(pool, np.array([0]), dist_l1, rng)[0]) for _ in range(50)}
    assert picks == {0, 1, 2, 3}  # nass = 0: random mating
    opt = optimizers.make("de", dim=5, budget=300, rng=2, mating="nass")
    assert np.all(opt.nass == 0)
    f = lambda x: (x**2).sum(axis=1)  # noqa: E731
    while not opt.stop():
        x = opt.ask()
        opt.tell(x, f(x))
    assert opt.nass.dtype.kind == "i" and np.abs(opt.nass).max() <= 4
    assert np.abs(opt.nass).max() >= 1  # the walk moved


def test_strict_replacement_and_the_discarded_last_generation():
    for replacement, replaced in (("not_worse", True), ("better", False)):
        opt = optimizers.make("de", dim=3, budget=30, rng=0, replacement=replacement)
        x = opt.ask()
        opt.tell(x, np.ones(10))
        y = opt.ask()
        opt.tell(y, np.ones(10))  # ties
        assert np.array_equal(opt.population, y) == replaced
    opt = optimizers.make("de", dim=3, budget=20, rng=0, last_generation="discard")
    x = opt.ask()
    opt.tell(x, np.arange(1.0, 11.0))
    y = opt.ask()
    opt.tell(y, np.zeros(10))  # better, but the generation that ends the budget is not merged
    assert np.array_equal(opt.population, x)
    assert np.array_equal(opt.recommend(), x[0]) and opt.result.fbest == 0.0


# ----------------------------------------------------------------------------- hierarchical estimates
def test_mmocap_h_de_and_h_pso_report_the_pose_after_six_steps(toy_sequence):
    """dehumanparttracker.cpp / psohumanparttracker.cpp: no elitism in the frame, so the
    estimate can fit worse than the frame's best; H-CMAES installs each step's best evaluated
    point only if it beats the frame's best (cmaeshumanparttracker.cpp): its estimate is the
    frame's best."""
    worse = {}
    for alg in ("h-de", "h-cmaes"):
        r = track(toy_sequence, alg, protocol="mmocap", budget=120, seed=0, frames=range(4))
        worse[alg] = r.fitness - r.best_fitness
    assert (worse["h-de"] > 1e-12).any() and (worse["h-de"] >= -1e-12).all()
    np.testing.assert_allclose(worse["h-cmaes"], 0.0, atol=1e-12)
    for alg in ("h-de", "h-pso"):  # the estimate is the wrapper's current point, not the best
        _, frames = _frames(toy_sequence, alg, 120, 2)
        for problem, opt, est in frames:
            np.testing.assert_array_equal(est, problem.to_full(opt.recommend()[None])[0])
    sp = sequence_problem(toy_sequence, "mmocap")
    kw = FrameSolver(sp, "h-de", 120, "mmocap")._hierarchy_kwargs(None)
    assert kw == {"keep": "always", "step_estimate": "recommend"}
    assert FrameSolver(sp, "h-cmaes", 120, "mmocap")._hierarchy_kwargs(None) == {
        "keep": "if_better",
        "step_estimate": "best",
    }


# ----------------------------------------------------------------------------- PSO vmax
def test_mmocap_pso_vmax_is_0025_absolute(toy_sequence):
    sp = sequence_problem(toy_sequence, "mmocap")
    solver = FrameSolver(sp, "pso", 100, "mmocap")
    problem, opt = solver.begin(0, toy_sequence.initial_pose, frame_rng(0, 0))
    solver.run(problem, opt)
    v = np.abs(opt.velocities) * sp.layout.radius  # rad and mm
    rot = np.array([a[0] != "t" for _, a in sp.layout.dofs])
    assert v[:, rot].max() <= 0.025 + 1e-12 and v[:, rot].max() > 0.02
    assert v[:, ~rot].max() <= 25.0 + 1e-9  # 0.025 m


# ----------------------------------------------------------------------------- bad input
def test_unknown_variants_list_the_valid_ones():
    with pytest.raises(ValueError, match="'hierarchy', 'mmocap'"):
        SearchRules(partitions="bandouch")
    with pytest.raises(ValueError, match="'best', 'mean', 'recommend'"):
        SearchRules(step_estimate="median")
    for option, value, valid in (
        ("crossover", "uniform", "'binomial', 'exponential'"),
        ("mating", "random", "'rank', 'nass'"),
        ("replacement", "always", "'not_worse', 'better'"),
        ("last_generation", "drop", "'keep', 'discard'"),
    ):
        with pytest.raises(ValueError, match=valid):
            optimizers.make("de", dim=3, budget=50, **{option: value})
    for option, value, valid in (
        ("beta_rule", "brent", "'exact', 'lagged_search'"),
        ("diffusion", "cov", "'covariance', 'capped_moments'"),
    ):
        with pytest.raises(ValueError, match=valid):
            optimizers.make("psapf", dim=3, budget=50, **{option: value})
    bad = get_protocol("mmocap").to_dict()
    bad["rules"]["de"]["options"]["crossover"] = "arithmetic"
    with pytest.raises(ValueError, match="'binomial', 'exponential'"):
        FrameSolver(_layout_only("39"), "de", 100, Protocol.from_dict(bad))


def _layout_only(layout):
    """A stand-in for a SequenceProblem with only the layout (no sequence, no renderer)."""
    from mocap_gym.problem.solver import _LayoutOnly

    p = get_protocol("mmocap")
    return _LayoutOnly(get_layout(layout, p.rotation_radius, p.translation_radius))


def test_options_that_do_not_apply_are_refused():
    with pytest.raises(ValueError, match="does not take option"):
        optimizers.make("pso", dim=3, budget=50, crossover="exponential")
    with pytest.raises(ValueError, match="does not take option"):
        optimizers.make("de-rand-1-bin", dim=3, budget=50, mating="nass")
    with pytest.raises(ValueError, match="only apply to diffusion='capped_moments'"):
        optimizers.make("apf", dim=3, budget=50, moment_dim=51)
    with pytest.raises(ValueError, match="apf family only"):
        Protocol(name="x", rules={"cmaes": SearchRules(partitions="mmocap")})
    with pytest.raises(ValueError, match="does not apply to a hierarchical"):
        FrameSolver(_layout_only("39"), "h-apf", 600, "mmocap")
    # mmocap's DE options are the code's DE's: DE/rand/1/bin under mmocap is refused, not
    # run with some of them dropped
    with pytest.raises(ValueError, match="does not take option"):
        FrameSolver(_layout_only("39"), "de-rand-1-bin", 100, "mmocap")


# ----------------------------------------------------------------------------- paper, fair
#: sha256 of the canonical JSON of paper's, fair's and aided's to_dict(), on main 30e69b0 (the
#: run identities and seeds of every grid derive from them)
BEFORE_DIGESTS = {
    "paper": "a4b8b1ebb36a4616",
    "fair": "9a0d596d899e9d0d",
    "aided": "d20a285b8d99d4a5",
}


@pytest.mark.parametrize("name", sorted(BEFORE_DIGESTS))
def test_paper_fair_and_aided_keep_their_data(name):
    text = json.dumps(get_protocol(name).to_dict(), sort_keys=True, separators=(",", ":"))
    assert hashlib.sha256(text.encode()).hexdigest()[:16] == BEFORE_DIGESTS[name]
