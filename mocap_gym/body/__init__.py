"""mocap_gym.body"""
