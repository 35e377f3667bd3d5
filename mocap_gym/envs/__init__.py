"""Gymnasium environments: ``mocap_gym/Frame-v0`` (one frame as an ask/tell episode) and
``mocap_gym/Control-v0`` (dynamic algorithm configuration of a zoo optimizer)."""

from gymnasium.envs.registration import register, registry

ENV_IDS = ("mocap_gym/Frame-v0", "mocap_gym/Control-v0")


def register_envs() -> None:
    """Register the environments with Gymnasium (idempotent)."""
    specs = {
        "mocap_gym/Frame-v0": "mocap_gym.envs.frame_env:FrameEnv",
        "mocap_gym/Control-v0": "mocap_gym.envs.control_env:ControlEnv",
    }
    for env_id, entry_point in specs.items():
        if env_id not in registry:
            register(id=env_id, entry_point=entry_point, disable_env_checker=False)


register_envs()
