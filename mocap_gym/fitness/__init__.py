"""The silhouette fitness of the paper (eq. 4–5) and the XOR variant, from counts.

The one owner of the formula: :func:`fitness_from_counts` per camera (eq. 4, or XOR),
:func:`candidate_fitness` the mean over cameras (eq. 5), :data:`FITNESS` the kinds (the
protocol's choices), and :mod:`mocap_gym.fitness._kernels` their compiled twin, which the fast
backend's kernel calls.

The frame's foreground masks with their precomputed counts, ``Foreground``, live beside the
rasterisers that use them: :class:`mocap_gym.rendering.foreground.Foreground`.
"""

from mocap_gym.fitness.silhouette import (
    FITNESS,
    candidate_fitness,
    fitness_from_counts,
    naive_fitness,
)

__all__ = ["FITNESS", "candidate_fitness", "fitness_from_counts", "naive_fitness"]
