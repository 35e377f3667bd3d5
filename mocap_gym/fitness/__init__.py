"""The silhouette fitness of the paper (eq. 4–5)."""

from mocap_gym.fitness.silhouette import Foreground, fitness_from_counts, naive_fitness

__all__ = ["Foreground", "fitness_from_counts", "naive_fitness"]
