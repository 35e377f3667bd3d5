"""mocap_gym.rendering"""
