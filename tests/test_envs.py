"""Frame-v0: the Gymnasium contract, budget accounting, rewards, starting states, bad input."""

from __future__ import annotations

import pickle

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import mocap_gym  # noqa: F401  (registers the envs)
from mocap_gym.envs.frame_env import FrameEnv


@pytest.fixture
def env(toy_sequence):
    return FrameEnv(sequences=toy_sequence, budget=25, batch_size=10)


def rollout(env, seed, n_episodes=2):
    rng = np.random.default_rng(seed)
    trace = []
    obs, info = env.reset(seed=seed)
    for _ in range(n_episodes):
        done = False
        while not done:
            a = rng.uniform(-1, 1, env.action_space.shape)
            obs, r, term, trunc, info = env.step(a)
            trace.append((r, info["best_fitness"], info["evaluations"]))
            done = term or trunc
        trace.append(("end", info["error_mm"], info["frame"]))
        obs, info = env.reset()
    return trace


def test_check_env(env):
    check_env(env, skip_render_check=True)


def test_registered_and_make(toy_sequence):
    env = gym.make("mocap_gym/Frame-v0", sequences=toy_sequence, budget=20, batch_size=5)
    obs, _ = env.reset(seed=0)
    assert env.observation_space.contains(obs)
    env.close()


def test_budget_exact_and_truncation(env):
    env.reset(seed=0)
    evaluated, steps = 0, 0
    while True:
        _, _, term, trunc, info = env.step(env.action_space.sample())
        evaluated += info["evaluated"]
        steps += 1
        assert not term
        if trunc:
            break
    assert evaluated == 25 == info["evaluations"]
    assert steps == 3
    assert info["evaluated"] == 5
    assert np.isnan(info["fitness"][5:]).all()
    assert np.isfinite(info["error_mm"])
    with pytest.raises(RuntimeError, match="reset"):
        env.step(env.action_space.sample())


def test_rewards_add_up_to_improvement(env):
    obs, info = env.reset(seed=0)
    start = info["start_fitness"]
    total = 0.0
    trunc = False
    while not trunc:
        _, r, _, trunc, info = env.step(env.action_space.sample())
        assert r >= 0
        assert r == info["reward_improvement"]
        total += r
    assert total == pytest.approx(start - info["best_fitness"])
    assert 0.0 <= info["best_fitness"] <= 1.0


def test_seeded_rollouts_identical(toy_sequence):
    a = rollout(FrameEnv(sequences=toy_sequence, budget=20, batch_size=10), seed=3)
    b = rollout(FrameEnv(sequences=toy_sequence, budget=20, batch_size=10), seed=3)
    assert a == b


def test_frames_advance_and_start_from_previous(env, toy_sequence):
    env.reset(seed=0)
    trunc = False
    while not trunc:
        _, _, _, trunc, info = env.step(np.zeros(env.action_space.shape))
    best0 = info["best_pose"]
    obs, info = env.reset()
    assert info["frame"] == 1
    np.testing.assert_allclose(env.problem.start_pose, best0)
    # zero action = the start pose, whose fitness at frame 0 (the true pose) is 0
    obs, info = env.reset(options={"frame": 0})
    np.testing.assert_allclose(env.problem.start_pose, toy_sequence.initial_pose)
    assert info["start_fitness"] == 0.0
    obs, info = env.reset(options={"frame": 2})
    np.testing.assert_allclose(env.problem.start_pose, toy_sequence.poses[1])


def test_ground_truth_never_in_observation(toy_sequence):
    env = FrameEnv(
        sequences=toy_sequence,
        budget=10,
        batch_size=5,
        observation=(
            "best_x",
            "best_fitness",
            "budget_left",
            "start_pose",
            "recent_x",
            "recent_fitness",
            "masks",
        ),
        recent=8,
    )
    check_env(env, skip_render_check=True)
    obs, info = env.reset(seed=0)
    assert "error_mm" not in info
    assert obs["masks"].shape == (4, 24, 32)
    assert obs["masks"].max() == 1
    obs, *_ = env.step(env.action_space.sample())
    assert np.isfinite(obs["recent_fitness"]).all()
    assert (obs["recent_fitness"][-5:] < 1).any()


def test_pickle_round_trip(env):
    env.reset(seed=1)
    env.step(np.zeros(env.action_space.shape))
    clone = pickle.loads(pickle.dumps(env))
    a = np.full(env.action_space.shape, 0.1)
    assert env.step(a)[1:4] == clone.step(a)[1:4]


def test_make_vec_sync(toy_sequence):
    venv = gym.make_vec(
        "mocap_gym/Frame-v0",
        num_envs=2,
        vectorization_mode="sync",
        sequences=toy_sequence,
        budget=10,
        batch_size=5,
    )
    obs, _ = venv.reset(seed=0)
    assert obs["best_x"].shape == (2, 39)
    obs, r, term, trunc, info = venv.step(venv.action_space.sample())
    assert r.shape == (2,)
    venv.close()


@pytest.mark.parametrize(
    ("action", "match"),
    [
        (np.zeros((10, 38)), "shape"),
        (np.full((10, 39), np.nan), "NaN"),
        (np.full((10, 39), 1.5), r"\[-1, 1\]"),
    ],
)
def test_bad_actions(env, action, match):
    env.reset(seed=0)
    with pytest.raises(ValueError, match=match):
        env.step(action)


def test_bad_arguments(toy_sequence):
    with pytest.raises(ValueError, match="layout"):
        FrameEnv(sequences=toy_sequence, layout="40")
    with pytest.raises(ValueError, match="budget"):
        FrameEnv(sequences=toy_sequence, budget=0)
    with pytest.raises(ValueError, match="observation"):
        FrameEnv(sequences=toy_sequence, observation=("truth",))
    env = FrameEnv(sequences=toy_sequence, budget=5)
    with pytest.raises(ValueError, match="reset options"):
        env.reset(options={"frmae": 1})
    with pytest.raises(ValueError, match="out of range"):
        env.reset(options={"frame": 99})


@pytest.mark.parametrize("layout", ["28", "51"])
def test_layouts(toy_sequence, layout):
    env = FrameEnv(sequences=toy_sequence, layout=layout, budget=5, batch_size=5)
    assert env.action_space.shape == (5, int(layout))
    env.reset(seed=0)
    env.step(env.action_space.sample())


def test_resolution_option(toy_sequence):
    env = FrameEnv(sequences=toy_sequence, budget=5, batch_size=5, resolution=(80, 60))
    _, info = env.reset(seed=0, options={"frame": 0})
    fg = env.sequence_problem.foreground(0)
    assert fg.shape == (4, 60, 80)
    native = toy_sequence.foreground(0).area
    assert np.allclose(fg.area * 4, native, rtol=0.15)  # a quarter of the pixels
    assert info["start_fitness"] < 0.2  # the true pose still fits at the lower resolution
    with pytest.raises(ValueError, match="resolution"):
        FrameEnv(sequences=toy_sequence, resolution=(0, 60))


def test_sequences_take_what_a_grid_takes(toy_sequence, tmp_path):
    """Frame-v0 resolves ``sequences`` with the bench's resolver: a sequence folder, a
    registered name and a Sequence mix; an unknown name is a ValueError with close matches."""
    from mocap_gym.datasets.formats.disk_write import save_sequence
    from mocap_gym.datasets.resolver import register_sequence, unregister_sequence

    folder = save_sequence(toy_sequence, tmp_path / "walk")
    register_sequence("toy-registered", lambda: toy_sequence)
    try:
        env = FrameEnv(sequences=[str(folder), "toy-registered", toy_sequence], budget=10)
        seen = []
        for key in (str(folder.resolve()), "toy-registered", 2):
            _, info = env.reset(options={"sequence": key, "frame": 1})
            seen.append(info["sequence"])
            assert np.isfinite(info["start_fitness"])
        assert seen == ["toy", "toy", "toy"]
        with pytest.raises(ValueError, match="unknown sequence 'builtin-smal/S1_walking'"):
            FrameEnv(sequences="builtin-smal/S1_walking")
        with pytest.raises(ValueError, match="a Sequence or a name a grid takes"):
            FrameEnv(sequences=[3])
    finally:
        unregister_sequence("toy-registered")


@pytest.mark.parametrize(("protocol", "start_kept"), [("fair", True), ("paper", False)])
def test_the_episode_estimate_follows_the_trackers_elitism(toy_sequence, protocol, start_kept):
    """Starting on the truth and evaluating only far candidates: under ``elitism = "all"``
    (fair) the episode's best pose is the start pose, under ``"hierarchical"`` (paper) a
    holistic search keeps its best evaluated, as :class:`FrameSolver` does."""
    env = FrameEnv(sequences=toy_sequence, budget=4, batch_size=4, protocol=protocol)
    truth = toy_sequence.poses[1]
    env.reset(seed=0, options={"frame": 1, "start_pose": truth})
    *_, truncated, info = env.step(np.full((4, env.dim), 0.9))
    assert truncated and info["best_fitness"] <= info["start_fitness"]
    assert np.array_equal(info["best_pose"], truth) == start_kept
