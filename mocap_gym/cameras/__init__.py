"""mocap_gym.cameras"""
