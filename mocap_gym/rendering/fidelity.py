"""Fidelity of the fast backend's geometries: IoU against pyrender's full skinned mesh.

The test poses are the rest pose plus poses with uniform ±0.5 rad noise on the rotations of the
39-DOF layout (:func:`fidelity_poses`); every camera of the rig is scored. pyrender (the
``"pyrender"`` backend, ``geometry="skinned"``) renders the 13,380-vertex MakeHuman mesh the
recordings show; :func:`fidelity_table` gives, per fast geometry, the IoU per pose and camera.
``examples/geometry_fidelity.py`` prints the table of docs/rendering.md.
"""

from __future__ import annotations

import numpy as np

from mocap_gym.body.layouts import get_layout
from mocap_gym.rendering.fast import GEOMETRIES, FastRenderer

__all__ = ["fidelity_poses", "fidelity_table", "format_fidelity", "iou"]


def fidelity_poses(body, n: int = 12, seed: int = 2, noise: float = 0.5) -> np.ndarray:
    """(n, 51): the rest pose, then n - 1 with uniform ±noise rad on the 39-DOF rotations."""
    layout = get_layout("39")
    rest = body.rest_pose()
    x = np.tile(layout.from_full(rest), (n, 1))
    rot = np.array([axis[0] == "r" for _, axis in layout.dofs])
    rng = np.random.default_rng(seed)
    x[1:, rot] += rng.uniform(-noise, noise, (n - 1, int(rot.sum())))
    return layout.to_full(x, base=rest)


def iou(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """IoU over the last two axes of two bool mask arrays (1 where both are empty)."""
    inter = (a & b).sum(axis=(-2, -1))
    union = (a | b).sum(axis=(-2, -1))
    return np.where(union > 0, inter / np.maximum(union, 1), 1.0)


def fidelity_table(
    rig, body, poses: np.ndarray, geometries: tuple[str, ...] = GEOMETRIES
) -> dict[str, np.ndarray]:
    """Per fast geometry, the IoU (N, V) of its masks against pyrender's skinned mesh."""
    from mocap_gym.rendering.pyrender_backend import PyrenderRenderer

    with PyrenderRenderer(rig, body, "skinned") as ref_renderer:
        ref = ref_renderer.render(poses)
    return {g: iou(FastRenderer(rig, body, g).render(poses), ref) for g in geometries}


def format_fidelity(table: dict[str, np.ndarray], camera_names: list[str]) -> str:
    """A markdown table: per geometry, mean IoU per camera, then mean and minimum overall."""
    head = "| geometry | " + " | ".join(camera_names) + " | mean | min |"
    lines = [head, "|" + "---|" * (len(camera_names) + 3)]
    for g, s in table.items():
        cams = " | ".join(f"{m:.4f}" for m in s.mean(axis=0))
        lines.append(f"| `{g}` | {cams} | **{s.mean():.4f}** | {s.min():.4f} |")
    return "\n".join(lines)
