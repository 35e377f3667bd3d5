"""mocap_gym.tracking"""
