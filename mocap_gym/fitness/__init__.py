"""The silhouette fitness of the paper (eq. 4–5) and the XOR variant, from counts.

The frame's foreground masks with their precomputed counts, ``Foreground``, live beside the
rasterisers that use them: :class:`mocap_gym.rendering.foreground.Foreground`.
"""

from mocap_gym.fitness.silhouette import FITNESS, fitness_from_counts, naive_fitness

__all__ = ["FITNESS", "fitness_from_counts", "naive_fitness"]
