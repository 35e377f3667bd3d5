"""Helpers shared by the test files: a toy sequence and random cameras.

A module with a name of its own (not ``tests.…``): the test files import it by this name
(``pythonpath = ["tests"]`` in pyproject.toml), however site-packages looks (a package there
may install a top-level ``tests``).
"""

from __future__ import annotations

import numpy as np

from mocap_gym.body.mesh import load_body
from mocap_gym.cameras import Camera, default_rig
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


def random_rotation(rng: np.random.Generator) -> np.ndarray:
    q = rng.normal(size=4)
    q /= np.linalg.norm(q)
    w, x, y, z = q
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def random_camera(
    rng: np.random.Generator,
    name: str = "cam",
    skew: bool = False,
    size: tuple[int, int] = (640, 480),
) -> Camera:
    """A camera looking at the origin region from 3-5 m, with HumanEva-like distortion."""
    R = random_rotation(rng)
    T = np.array([rng.uniform(-300, 300), rng.uniform(-300, 300), rng.uniform(3000, 5000)])
    return Camera(
        name=name,
        width=size[0],
        height=size[1],
        fc=rng.uniform(500, 1000, size=2),
        cc=np.array(size) / 2 + rng.uniform(-20, 20, size=2),
        alpha_c=rng.uniform(-0.01, 0.01) if skew else 0.0,
        kc=[
            rng.uniform(-0.3, -0.1),
            rng.uniform(0, 0.2),
            *rng.uniform(-1e-3, 1e-3, 2),
            rng.uniform(-0.05, 0.05),
        ],
        R=R,
        T=T,
    )


def points_near_origin(rng: np.random.Generator, n: int, radius: float = 1200.0) -> np.ndarray:
    """World points (n, 3) mm within ``radius`` of the origin (in front of random_camera)."""
    return rng.uniform(-radius, radius, size=(n, 3))
