"""IoU of the fast backend's geometries against pyrender's full skinned mesh, per camera.

    PYOPENGL_PLATFORM=egl python examples/geometry_fidelity.py [--subject model] [--poses 12]

Poses: the rest pose plus poses with uniform ±0.5 rad on the 39-DOF rotations (seed 2, the
poses of tests/test_render_pyrender.py); the default 4-camera rig at 640x480. Prints the
markdown table of docs/rendering.md.
"""

from __future__ import annotations

import argparse
import os

os.environ.setdefault("PYOPENGL_PLATFORM", "egl")


def main() -> None:
    from mocap_gym.body.mesh import load_body
    from mocap_gym.cameras import default_rig
    from mocap_gym.rendering.fidelity import fidelity_poses, fidelity_table, format_fidelity

    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--subject", default="model")
    p.add_argument("--poses", type=int, default=12, help="rest + N-1 random poses (default 12)")
    p.add_argument("--seed", type=int, default=2)
    args = p.parse_args()
    body, rig = load_body(args.subject), default_rig()
    table = fidelity_table(rig, body, fidelity_poses(body, args.poses, args.seed))
    print(format_fidelity(table, list(rig.names)))
    for g, s in table.items():
        print(f"{g}: rest pose {s[0].mean():.4f}, posed mean {s[1:].mean():.4f}")


if __name__ == "__main__":
    main()
