"""Control-v0: knobs reach the optimizer, observations are finite, episodes end, vector envs."""

from __future__ import annotations

import pickle

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import mocap_gym  # noqa: F401
from mocap_gym.envs.control_env import FEATURES, ControlEnv


@pytest.mark.parametrize(
    ("optimizer", "hierarchical"), [("cmaes", False), ("apf", False), ("pso", True), ("de", False)]
)
def test_check_env_and_episode(toy_sequence, optimizer, hierarchical):
    env = ControlEnv(toy_sequence, optimizer=optimizer, hierarchical=hierarchical, budget=60)
    check_env(env, skip_render_check=True)
    obs, _ = env.reset(seed=0)
    assert obs.shape == (len(FEATURES),)
    trunc, rewards = False, []
    while not trunc:
        obs, r, term, trunc, info = env.step(env.action_space.sample())
        assert not term
        assert np.isfinite(obs).all()
        assert env.observation_space.contains(obs)
        rewards.append(r)
    assert info["evaluations"] == 60
    assert rewards[-1] == pytest.approx(-info["frame_fitness"])
    assert all(r == 0 for r in rewards[:-1])
    assert np.isfinite(info["error_mm"])
    with pytest.raises(RuntimeError):
        env.step(env.action_space.sample())


def test_knobs_reach_the_optimizer(toy_sequence):
    env = ControlEnv(toy_sequence, optimizer="apf", budget=60)
    env.reset(seed=0)
    env.step(np.array([1.0]))
    assert env.opt.survival_rate == pytest.approx(0.95)
    _, _, _, _, info = env.step(np.array([-3.0]))  # clipped
    assert info["clipped"]
    assert env.opt.survival_rate == pytest.approx(0.05)
    cma = ControlEnv(toy_sequence, optimizer="cmaes", budget=60)
    cma.reset(seed=0)
    # the declared knob: sigma in [1e-4, 2] search radii on a log scale
    cma._apply(np.array([1.0]))  # what step() does before each generation
    assert cma.opt.sigma == pytest.approx(2.0)
    cma._apply(np.array([-1.0]))
    assert cma.opt.sigma == pytest.approx(1e-4)
    cma._apply(np.array([0.0]))  # the geometric middle
    assert cma.opt.sigma == pytest.approx(np.sqrt(2.0 * 1e-4))
    de = ControlEnv(toy_sequence, optimizer="de", budget=60)
    de.reset(seed=0)
    de.step(np.array([-1.0, 1.0]))
    assert (pytest.approx(0.05), pytest.approx(1.0)) == (de.opt.F, de.opt.CR)


def test_share_knob_changes_hierarchy_budgets(toy_sequence):
    env = ControlEnv(toy_sequence, optimizer="pso", hierarchical=True, budget=120)
    env.reset(seed=0)
    even = env.opt.step_budgets
    env.step(np.array([0.0, 1.0]))  # the first step gets everything it can
    assert env.opt.step_budgets != even
    assert sum(env.opt.step_budgets) == env.solver.optimizer_budget == 119  # fair: 1 for the start


def test_shaped_reward_and_sequence_episode(toy_sequence):
    env = ControlEnv(
        toy_sequence, optimizer="cmaes", budget=30, episode="sequence", reward="shaped"
    )
    _, info = env.reset(seed=1)
    frames, total, trunc = set(), 0.0, False
    while not trunc:
        _, r, _, trunc, info = env.step(np.zeros(1))
        assert r >= 0
        assert r == info["reward_improvement"]
        frames.add(info["frame"])
        total += r
    assert frames == set(range(len(toy_sequence)))
    assert np.isfinite(info["mean_error_mm"])


def test_seeded_and_pickles(toy_sequence):
    def run(env):
        env.reset(seed=5)
        return [env.step(np.full(1, 0.3))[1:4] for _ in range(3)]

    a = ControlEnv(toy_sequence, optimizer="cmaes", budget=60, reward="shaped")
    assert run(a) == run(ControlEnv(toy_sequence, optimizer="cmaes", budget=60, reward="shaped"))
    a.reset(seed=2)
    a.step(np.zeros(1))
    b = pickle.loads(pickle.dumps(a))
    assert a.step(np.zeros(1))[1:4] == b.step(np.zeros(1))[1:4]


def test_bad_input(toy_sequence):
    with pytest.raises(ValueError, match="declares no knobs"):
        ControlEnv(toy_sequence, optimizer="random")
    with pytest.raises(ValueError, match="episode"):
        ControlEnv(toy_sequence, episode="forever")
    env = ControlEnv(toy_sequence, optimizer="de", budget=30)
    env.reset(seed=0)
    with pytest.raises(ValueError, match="shape"):
        env.step(np.zeros(3))
    with pytest.raises(ValueError, match="finite"):
        env.step(np.array([np.nan, 0.0]))


@pytest.mark.parametrize("mode", ["sync", "async"])
@pytest.mark.parametrize("env_id", ["mocap_gym/Frame-v0", "mocap_gym/Control-v0"])
def test_make_vec(toy_sequence, env_id, mode):
    kwargs = {"sequences": toy_sequence, "budget": 20}
    venv = gym.make_vec(env_id, num_envs=2, vectorization_mode=mode, **kwargs)
    try:
        venv.reset(seed=[0, 1])
        _, r, _, _, _ = venv.step(venv.action_space.sample())
        assert r.shape == (2,)
    finally:
        venv.close()


def test_with_carry_the_sigma_knob_acts_on_the_carried_sigma(toy_sequence):
    """``carry``: the next frame's CMA-ES starts from the step size the agent left it with."""
    from mocap_gym.problem import get_protocol

    carry = get_protocol("fair").replace(name="fair+carry", carry="all")
    env = ControlEnv(toy_sequence, optimizer="cmaes", budget=40, episode="sequence", protocol=carry)
    env.reset(seed=0)
    frame = env.problem.frame
    while env.problem.frame == frame:
        env.step(np.array([-1.0]))  # sigma -> 1e-4 radius before every generation
    assert env.problem.frame == frame + 1
    # the new frame's optimizer was warm-started: its sigma is the one the agent set (up to
    # pycma's own step-size update after the last generation), far below a cold start's
    assert env.opt.sigma < 1e-2
    cold = ControlEnv(toy_sequence, optimizer="cmaes", budget=40, episode="sequence")
    cold.reset(seed=0)
    assert cold.opt.sigma == pytest.approx(0.1)  # fair: sigma0 = the spread
