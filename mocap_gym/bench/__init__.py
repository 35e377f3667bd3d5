"""mocap_gym.bench"""
