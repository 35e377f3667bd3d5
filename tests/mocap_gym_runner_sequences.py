"""Sequence factories of tests/test_bench_runner.py, importable by name in worker processes.

A module of its own (not ``tests.*``): a package named ``tests`` may be installed in
site-packages (skelo's is), and a worker process must find these functions by
``mocap_gym_runner_sequences:<name>``.
"""

from __future__ import annotations

import functools
import os
import signal

import numpy as np


@functools.lru_cache(maxsize=1)
def tiny_sequence():
    from mocap_gym.body.mesh import load_body
    from mocap_gym.cameras.default import default_rig
    from mocap_gym.datasets.sequence import ArraySequence
    from mocap_gym.rendering import make_renderer

    rig = default_rig(64, 48)
    body = load_body("model")
    t = 3
    poses = np.repeat(body.rest_pose()[None], t, axis=0)
    poses[:, 0] += 20.0 * np.arange(t)  # mm along x
    poses[:, 3 + 3 * 12] = np.linspace(0.0, 0.3, t)  # a hip swing (rad)
    masks = make_renderer("fast", rig, body).render(poses)
    return ArraySequence(
        "tiny", rig, masks, body.markers(poses), fps=60.0, poses=poses, subject="model"
    )


def broken_sequence():
    raise RuntimeError("this sequence cannot be loaded")


def dying_sequence():
    os.kill(os.getpid(), signal.SIGKILL)  # a worker killed (OOM killer, segfault)
