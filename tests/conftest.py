"""Shared fixtures: a tiny synthetic sequence rendered with the fast backend (no GL needed)."""

from __future__ import annotations

import numpy as np
import pytest

from mocap_gym.body.mesh import load_body
from mocap_gym.cameras import default_rig
from mocap_gym.datasets.sequence import ArraySequence


def make_toy_sequence(n_frames: int = 4, size: tuple[int, int] = (160, 120), seed: int = 0):
    """A smooth random motion of subject S1 seen by the default rig, ideal masks."""
    from mocap_gym.rendering import make_renderer

    body = load_body("S1")
    rig = default_rig(*size)
    rng = np.random.default_rng(seed)
    poses = np.repeat(body.rest_pose()[None], n_frames, axis=0)
    poses[:, 3:] += np.cumsum(rng.normal(0.0, 0.03, (n_frames, 48)), axis=0)
    poses[:, 1] += 15.0 * np.arange(n_frames)
    masks = make_renderer("fast", rig, body).render(poses)
    return ArraySequence(
        "toy", rig, masks, body.markers(poses), fps=60.0, poses=poses, subject="S1"
    )


@pytest.fixture(scope="session")
def toy_sequence():
    return make_toy_sequence()
