"""The silhouette fitness of the paper (eq. 4–5) and the XOR variant, from counts."""

from typing import Any

from mocap_gym.fitness.silhouette import FITNESS, fitness_from_counts, naive_fitness

__all__ = ["FITNESS", "Foreground", "fitness_from_counts", "naive_fitness"]


def __getattr__(name: str) -> Any:
    # Foreground moved beside the rasterisers (mocap_gym.rendering.foreground); imported on
    # first use so that this floor does not import the rendering floor.
    if name == "Foreground":
        from mocap_gym.rendering.foreground import Foreground

        return Foreground
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
