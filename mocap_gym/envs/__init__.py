"""mocap_gym.envs"""
