"""mocap_gym.datasets"""
