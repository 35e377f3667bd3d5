"""mocap_gym.fitness"""
