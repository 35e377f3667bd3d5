"""Drive ``mocap_gym/Frame-v0`` with a random agent, the Gymnasium way.

python examples/random_agent.py --episodes 3
"""

from __future__ import annotations

import argparse

import gymnasium as gym

import mocap_gym  # noqa: F401  (registers mocap_gym/Frame-v0)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sequence", default="builtin-small/S1_walking")
    parser.add_argument("--episodes", type=int, default=3, help="frames to track")
    parser.add_argument("--budget", type=int, default=200)
    args = parser.parse_args(argv)

    env = gym.make("mocap_gym/Frame-v0", sequences=args.sequence, budget=args.budget, batch_size=10)
    env.action_space.seed(0)
    obs, info = env.reset(seed=0)
    for _ in range(args.episodes):
        episode_return, truncated = 0.0, False
        while not truncated:
            action = env.action_space.sample()  # a batch of 10 candidates in [-1, 1]^39
            obs, reward, terminated, truncated, info = env.step(action)
            episode_return += reward
        print(
            f"frame {info['frame']}: return {episode_return:.4f}, best fitness "
            f"{info['best_fitness']:.4f}, error {info['error_mm']:.1f} mm "
            f"after {info['evaluations']} evaluations"
        )
        obs, info = env.reset()  # the next frame, starting from this frame's best pose
    env.close()


if __name__ == "__main__":
    main()
