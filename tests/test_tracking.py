"""The tracker: frame-after-frame estimates, seeding, hierarchy, divergence, exports."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from mocap_gym.datasets.motion.bvh import poses_from_skeleton_bvh, read_bvh
from mocap_gym.problem import SequenceProblem
from mocap_gym.problem.frame_start import frame_rng
from mocap_gym.tracking.export import export_bvh, export_csv
from mocap_gym.tracking.tracker import track


@pytest.fixture(scope="module")
def tracking(toy_sequence):
    return SequenceProblem(toy_sequence, layout="39")


def test_track_reports_every_frame(tracking, toy_sequence):
    res = track(tracking, "cmaes", protocol="paper", budget=60, seed=0)
    n = len(toy_sequence)
    assert res.frames.tolist() == list(range(n))
    assert (res.evaluations == 60).all()
    assert np.isfinite(res.error_mm).all()
    assert ((res.fitness >= 0) & (res.fitness <= 1)).all()
    assert (res.wall_s > 0).all()
    assert res.poses.shape == (n, 51)
    df = res.to_frame()
    assert list(df["frame"]) == list(range(n))
    assert "mean error" in res.summary()


def test_same_seed_same_track(tracking):
    a = track(tracking, "pso", protocol="paper", budget=40, seed=3)
    b = track(tracking, "pso", protocol="paper", budget=40, seed=3)
    c = track(tracking, "pso", protocol="paper", budget=40, seed=4)
    np.testing.assert_array_equal(a.poses, b.poses)
    assert not np.array_equal(a.poses, c.poses)


def test_frames_are_independent_of_scheduling(tracking):
    # frame 2 started from the same pose with the same seed gives the same estimate
    full = track(tracking, "de", protocol="paper", budget=30, seed=1)
    part = track(tracking, "de", protocol="paper", budget=30, seed=1, frames=range(0, 3))
    np.testing.assert_array_equal(full.poses[:3], part.poses)
    assert frame_rng(1, 2).integers(1 << 30) == frame_rng(1, 2).integers(1 << 30)


def test_estimate_starts_from_previous_frame(tracking, toy_sequence):
    # a zero-budget-like run: random search with 1 evaluation can only move within the box
    res = track(tracking, "random", protocol="paper", budget=1, seed=0)
    radius = tracking.layout.radius
    prev = np.vstack([toy_sequence.initial_pose, res.poses[:-1]])
    step = tracking.layout.from_full(res.poses) - tracking.layout.from_full(prev)
    assert (np.abs(step) <= radius + 1e-9).all()


def test_hierarchical_and_psapf(tracking):
    h = track(tracking, "h-cmaes", protocol="paper", budget=60, seed=0)
    assert h.hierarchical
    assert h.optimizer == "h-cmaes"
    assert (h.evaluations == 60).all()
    p = track(tracking, "psapf", protocol="paper", budget=60, seed=0)
    assert (p.evaluations == 60).all()
    with pytest.raises(ValueError, match="already hierarchical"):
        track(tracking, "h-pso", protocol="paper", budget=60, hierarchy="paper")


def test_divergence_is_reported(tracking):
    res = track(
        tracking,
        "random",
        protocol="paper",
        budget=5,
        seed=0,
        divergence_mm=0.0,
        divergence_frames=2,
    )
    assert res.diverged_at == 0
    assert "DIVERGED" in res.summary()
    ok = track(tracking, "random", protocol="paper", budget=5, seed=0, divergence_mm=1e9)
    assert ok.diverged_at is None


def test_bad_input(tracking):
    with pytest.raises(ValueError, match="close matches: cmaes"):
        track(tracking, "cmaess", protocol="paper", budget=10)
    with pytest.raises(ValueError, match="option"):
        track(tracking, "cmaes", {"sigma": 0.3}, protocol="paper", budget=10)
    with pytest.raises(ValueError, match="consecutive"):
        track(tracking, "cmaes", protocol="paper", budget=10, frames=[0, 2])
    with pytest.raises(ValueError, match="budget"):
        track(tracking, "cmaes", protocol="paper", budget=0)


def test_exports(tmp_path, tracking, toy_sequence):
    res = track(tracking, "random", protocol="paper", budget=3, seed=0)
    csv = export_csv(tmp_path / "joints.csv", tracking.body, res.poses, res.frames)
    df = pd.read_csv(csv)
    assert len(df) == len(toy_sequence)
    assert {"frame", "Root_x", "LWrist_z", "head_z"} <= set(df.columns)
    np.testing.assert_allclose(
        df[["head_x", "head_y", "head_z"]].to_numpy(),
        tracking.body.markers(res.poses)[:, 2],
        atol=1e-3,
    )
    bvh = export_bvh(tmp_path / "track.bvh", tracking.body, res.poses, fps=toy_sequence.fps)
    back = poses_from_skeleton_bvh(read_bvh(bvh), tracking.body.skeleton)
    np.testing.assert_allclose(
        tracking.body.markers(np.asarray(back)), tracking.body.markers(res.poses), atol=1e-2
    )


def test_hold_baseline(tracking, toy_sequence):
    from mocap_gym.tracking.tracker import hold_baseline

    e = hold_baseline(tracking)
    assert e.shape == (len(toy_sequence),)
    assert e[0] == pytest.approx(0.0, abs=1e-9)  # frame 0 starts at the true pose
    assert (e[1:] > 0).all()
