"""Tests of the fitness's optimum near the truth (mocap_gym.tracking.optimum)."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

import mocap_gym
from mocap_gym.datasets.sequence import ArraySequence
from mocap_gym.problem import SequenceProblem
from mocap_gym.problem.frame_start import start_pose
from mocap_gym.tracking.optimum import frame_optimum, optimum_baseline

from mocap_gym_testkit import make_toy_sequence


@pytest.fixture(scope="module")
def toy():
    return make_toy_sequence(n_frames=5, size=(96, 72), seed=4)


@pytest.fixture(scope="module")
def dilated(toy):
    """The toy with every mask grown by 2 pixels: the truth no longer fits exactly."""
    kernel = np.ones((5, 5), np.uint8)
    masks = np.array(
        [[cv2.dilate(m.astype(np.uint8), kernel) > 0 for m in frame] for frame in toy._masks]
    )
    return ArraySequence(
        "dilated", toy.rig, masks, toy.markers, fps=60.0, poses=toy.poses, subject="S1"
    )


def test_exact_masks_leave_the_truth_optimal(toy) -> None:
    # the masks are the model's own silhouettes at the truth: fitness 0 there, nothing beats it
    b = optimum_baseline(toy, layout="51", evaluations=64)
    assert b.frames.tolist() == list(range(len(toy)))
    np.testing.assert_allclose(b.truth_fitness, 0.0, atol=1e-12)
    np.testing.assert_allclose(b.fitness, 0.0, atol=1e-12)
    np.testing.assert_allclose(b.error_mm, 0.0, atol=1e-9)
    assert b.mean_error_mm == pytest.approx(0.0, abs=1e-9)


def test_noisy_masks_move_the_optimum_off_the_truth(dilated) -> None:
    tr = SequenceProblem(dilated, layout="51")
    b = optimum_baseline(tr, evaluations=400, popsize=16, every=2)
    assert b.frames.tolist() == [0, 2, 4]
    assert np.all(b.truth_fitness > 0.0)
    assert np.all(b.fitness < b.truth_fitness)  # the search found poses that fit better
    assert np.all(b.error_mm > 0.0)
    # the reported error is the best evaluated pose's
    o = frame_optimum(tr, 2, start_pose(dilated, 0), evaluations=400, popsize=16)
    assert o.fitness == pytest.approx(b.fitness[1])
    assert o.error_mm == pytest.approx(tr.error_mm(o.pose, 2))
    assert tr.score(o.pose[None], tr.foreground(2))[0] == pytest.approx(o.fitness)


def test_one_seed_gives_the_same_optima(dilated) -> None:
    tr = SequenceProblem(dilated, layout="39")
    a = optimum_baseline(tr, frames=range(1, 3), evaluations=96, seed=3)
    b = optimum_baseline(tr, frames=range(1, 3), evaluations=96, seed=3)
    c = optimum_baseline(tr, frames=range(1, 3), evaluations=96, seed=4)
    np.testing.assert_array_equal(a.error_mm, b.error_mm)
    assert a.frames.tolist() == [1, 2]
    assert not np.array_equal(a.fitness, c.fitness)


def test_the_budget_is_kept(dilated) -> None:
    tr = SequenceProblem(dilated, layout="39")
    calls = []
    score = tr.score

    def counting(full, fg):
        calls.append(len(full))
        return score(full, fg)

    tr.score = counting
    frame_optimum(tr, 1, dilated.poses[0], evaluations=50, popsize=16)
    # the truth's own score, then at most 50 candidates
    assert calls[0] == 1 and sum(calls[1:]) <= 50 and max(calls[1:]) <= 16


def test_the_stable_name() -> None:
    assert mocap_gym.optimum_baseline is optimum_baseline


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"every": 0}, "every must be an integer >= 1"),
        ({"evaluations": 1}, "evaluations must be an integer >= 2"),
        ({"popsize": True}, "popsize must be an integer >= 2"),
        ({"evaluations": 2.5}, "evaluations must be an integer"),
    ],
)
def test_bad_arguments(toy, kwargs, match) -> None:
    with pytest.raises(ValueError, match=match):
        optimum_baseline(toy, **kwargs)


def test_a_sequence_without_true_poses(toy) -> None:
    seq = ArraySequence("nopose", toy.rig, toy._masks, toy.markers, fps=60.0,
                        initial_pose=toy.poses[0], subject="S1")  # fmt: skip
    with pytest.raises(ValueError, match="no true poses"):
        optimum_baseline(seq)
    with pytest.raises(ValueError, match="no valid true pose at frame 1"):
        frame_optimum(SequenceProblem(seq), 1, toy.poses[0])
    with pytest.raises(IndexError, match="frame 99 out of range"):
        frame_optimum(SequenceProblem(toy), 99, toy.poses[0])
