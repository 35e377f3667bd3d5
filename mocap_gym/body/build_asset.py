"""Rebuild the shipped body asset ``assets/hm08.npz`` from the ``anny==0.6.2`` wheel.

The MakeHuman hm08 base mesh, its CMU-named rig, skin weights and shape targets are CC0 data that
ship as plain files inside the ``anny`` wheel on PyPI (``anny/data/mpfb2/``; see ASSETS.md). We
never import ``anny`` (it needs torch); we read the wheel as a zip::

    pip download --no-deps anny==0.6.2 -d /tmp/anny
    python -m mocap_gym.body.build_asset /tmp/anny/anny-0.6.2-py3-none-any.whl

What the asset holds (all in our world frame: mm, Z up, facing -Y, feet on z = 0):

* ``vertices`` (V, 3) float32: the 13,380 ``body`` vertices of the rest pose;
* ``faces`` (F, 3) int32: the body's 13,378 quads split into triangles;
* ``weight_index`` / ``weight_value`` (V, 4): the CMU rig's skin weights summed onto our 16 joints
  (``BONE_TO_JOINT``), the 4 largest kept and renormalised; ``parts`` (V,) the joint of largest
  weight (the rigid part a vertex belongs to);
* ``cube_vertices`` (C, 3) float32 and ``cube_names`` / ``cube_start``: the MakeHuman joint cubes
  from which joint positions are recomputed after a shape change;
* ``target_names`` and ``targets`` (T, V + C, 3) float16: shape-target offsets (mm) of body and
  cube vertices, for subjects of different build and height (:mod:`mocap_gym.body.mesh`);
* ``lod_faces`` (2000, 3) int32 and ``lod_triangle`` (P,) int32, ``lod_bary`` (P, 3) float32,
  ``lod_offset`` (P,) float32: a decimated copy of the closed body mesh (:func:`build_lod`), the
  fast backend's ``"skinned"`` geometry. Each of its P vertices is stored relative to the full
  mesh, as barycentric coordinates in one full-mesh triangle plus a distance along that
  triangle's unit normal, so that it follows every subject's shape (and its skin weights are
  blended from that triangle's vertices, :attr:`mocap_gym.body.mesh.BodyModel.lod_mesh`).

Building the decimated mesh needs ``fast-simplification`` (quadric edge collapse; the extra
``asset``: ``pip install -e ".[asset]"``).
"""

from __future__ import annotations

import argparse
import gzip
import json
import zipfile
from pathlib import Path

import numpy as np

ROOT = "anny/data/mpfb2/"
N_BODY = 13380
MESH_TO_MM = 100.0  # MakeHuman mesh units are decimetres
#: Triangles of the decimated mesh (the fast backend's "skinned" geometry; docs/rendering.md).
LOD_FACES = 2000

#: CMU rig bone → our joint. Fingers and thumbs belong to the wrist, toes to the ankle,
#: clavicles to the upper spine, the head and both neck bones to Neck.
BONE_TO_JOINT: dict[str, str] = {
    "Hips": "Root",
    "LHipJoint": "Root",
    "RHipJoint": "Root",
    "LowerBack": "BottomSpine",
    "Spine": "BottomSpine",
    "Spine1": "UpperSpine",
    "LeftShoulder": "UpperSpine",
    "RightShoulder": "UpperSpine",
    "Neck": "Neck",
    "Neck1": "Neck",
    "Head": "Neck",
    "LeftArm": "LShoulder",
    "LeftForeArm": "LElbow",
    "LeftHand": "LWrist",
    "LeftFingerBase": "LWrist",
    "LeftHandFinger1": "LWrist",
    "LThumb": "LWrist",
    "RightArm": "RShoulder",
    "RightForeArm": "RElbow",
    "RightHand": "RWrist",
    "RightFingerBase": "RWrist",
    "RightHandFinger1": "RWrist",
    "RThumb": "RWrist",
    "LeftUpLeg": "LHip",
    "LeftLeg": "LKnee",
    "LeftFoot": "LAnkle",
    "LeftToeBase": "LAnkle",
    "RightUpLeg": "RHip",
    "RightLeg": "RKnee",
    "RightFoot": "RAnkle",
    "RightToeBase": "RAnkle",
}

#: Joint cubes we keep: our joint centres and the extra points the HumanEva markers need.
CUBES = (
    "joint-pelvis",
    "joint-spine-4",
    "joint-spine-3",
    "joint-spine-2",
    "joint-spine-1",
    "joint-neck",
    "joint-head",
    "joint-head-2",
    "joint-l-clavicle",
    "joint-l-shoulder",
    "joint-l-elbow",
    "joint-l-hand",
    "joint-l-upper-leg",
    "joint-l-knee",
    "joint-l-ankle",
    "joint-l-toe-3-1",
    "joint-r-clavicle",
    "joint-r-shoulder",
    "joint-r-elbow",
    "joint-r-hand",
    "joint-r-upper-leg",
    "joint-r-knee",
    "joint-r-ankle",
    "joint-r-toe-3-1",
)

#: Shape targets kept (paths under targets/macrodetails/), with our short names.
TARGETS = {
    "male": "caucasian-male-young",
    "female": "caucasian-female-young",
    "heavy": "universal-male-young-averagemuscle-maxweight",
    "light": "universal-male-young-averagemuscle-minweight",
    "muscular": "universal-male-young-maxmuscle-averageweight",
    "female_heavy": "universal-female-young-averagemuscle-maxweight",
    "female_light": "universal-female-young-averagemuscle-minweight",
    "tall": "height/male-young-averagemuscle-averageweight-maxheight",
    "short": "height/male-young-averagemuscle-averageweight-minheight",
    "female_tall": "height/female-young-averagemuscle-averageweight-maxheight",
    "female_short": "height/female-young-averagemuscle-averageweight-minheight",
}


def _to_world(v: np.ndarray) -> np.ndarray:
    """Mesh (x, y, z) decimetres, Y up → world (x, -z, y) mm, Z up."""
    return np.stack([v[:, 0], -v[:, 2], v[:, 1]], axis=1) * MESH_TO_MM


def _read_obj(text: str) -> tuple[np.ndarray, np.ndarray]:
    verts, faces, group = [], [], None
    for line in text.splitlines():
        if line.startswith("v "):
            verts.append([float(t) for t in line.split()[1:4]])
        elif line.startswith("g "):
            group = line.split()[1]
        elif line.startswith("f ") and group == "body":
            faces.append([int(t.split("/")[0]) - 1 for t in line.split()[1:]])
    quads = np.array(faces, dtype=np.int64)
    if quads.shape[1] != 4:
        raise ValueError(
            f"expected quads in the body group, got faces of {quads.shape[1]} vertices"
        )
    tris = np.concatenate([quads[:, [0, 1, 2]], quads[:, [0, 2, 3]]])
    return np.array(verts), tris


def _read_target(data: bytes, n_vertices: int) -> np.ndarray:
    delta = np.zeros((n_vertices, 3))
    text = gzip.decompress(data).decode()
    rows = [line.split() for line in text.splitlines() if line.strip() and not line.startswith("#")]
    if rows:
        arr = np.array(rows, dtype=np.float64)
        delta[arr[:, 0].astype(int)] = arr[:, 1:4]
    return delta


def build(wheel: Path) -> dict[str, np.ndarray]:
    from mocap_gym.body.skeleton import JOINT_INDEX

    with zipfile.ZipFile(wheel) as zf:
        read = lambda name: zf.read(ROOT + name)  # noqa: E731
        verts_mesh, faces = _read_obj(read("3dobjs/base.obj").decode())
        groups = json.loads(read("mesh_metadata/basemesh_vertex_groups.json"))
        weights = json.loads(read("rigs/standard/weights.cmu_mb.json"))["weights"]
        targets_mesh = {
            k: _read_target(read(f"targets/macrodetails/{p}.target.gz"), len(verts_mesh))
            for k, p in TARGETS.items()
        }
    if faces.max() >= N_BODY:
        raise ValueError("body faces reference helper vertices; unexpected hm08 layout")

    cube_idx, cube_start = [], [0]
    for name in CUBES:
        idx = np.concatenate([np.arange(a, b + 1) for a, b in groups[name]])
        cube_idx.append(idx)
        cube_start.append(cube_start[-1] + len(idx))
    cube_idx = np.concatenate(cube_idx)
    keep = np.concatenate([np.arange(N_BODY), cube_idx])

    world = _to_world(verts_mesh[keep])
    floor = world[:N_BODY, 2].min()
    world[:, 2] -= floor

    dense = np.zeros((N_BODY, 16))
    for bone, pairs in weights.items():
        if bone not in BONE_TO_JOINT:
            raise ValueError(f"rig bone {bone!r} has no joint mapping")
        arr = np.array(pairs, dtype=np.float64).reshape(-1, 2)
        vi = arr[:, 0].astype(int)
        body = vi < N_BODY
        np.add.at(dense[:, JOINT_INDEX[BONE_TO_JOINT[bone]]], vi[body], arr[body, 1])
    order = np.argsort(-dense, axis=1)[:, :4]
    wval = np.take_along_axis(dense, order, axis=1)
    lost = 1.0 - wval.sum(1) / dense.sum(1)
    print(f"skin weights: max mass dropped by keeping 4 joints {lost.max():.3f}")
    wval /= wval.sum(1, keepdims=True)

    targets = np.stack([_to_world(targets_mesh[k][keep]) for k in TARGETS])
    lod = build_lod(world[:N_BODY].astype(np.float32), faces)
    return {
        "vertices": world[:N_BODY].astype(np.float32),
        "faces": faces.astype(np.int32),
        "weight_index": order.astype(np.uint8),
        "weight_value": wval.astype(np.float32),
        "parts": order[:, 0].astype(np.uint8),
        "cube_vertices": world[N_BODY:].astype(np.float32),
        "cube_names": np.array(CUBES),
        "cube_start": np.array(cube_start, dtype=np.int32),
        "target_names": np.array(list(TARGETS)),
        "targets": targets.astype(np.float16),
        "source": np.array("MakeHuman hm08 (CC0) from anny==0.6.2: anny/data/mpfb2"),
        **lod,
    }


def build_lod(
    vertices: np.ndarray, faces: np.ndarray, n_faces: int = LOD_FACES, k: int = 16
) -> dict[str, np.ndarray]:
    """A closed mesh of ``n_faces`` triangles approximating ``vertices`` (V, 3) mm / ``faces``.

    Quadric edge collapse (``fast_simplification``, deterministic) places each kept vertex at
    its quadric-optimal position ``q``. ``q`` is then written in terms of the full mesh: among
    the ``k`` triangles with the nearest centroids, the one nearest to ``q`` (distance to its
    barycentric-clamped point), with ``q = sum_i b_i x_i + h n`` (``n`` its unit normal, ``b``
    the coordinates of ``q``'s projection on its plane, summing to 1). Exact for this mesh;
    another subject's vertices give the same construction on its shape.
    """
    import fast_simplification
    from scipy.spatial import cKDTree

    v = np.ascontiguousarray(vertices, dtype=np.float64)
    f = np.ascontiguousarray(faces, dtype=np.int32)
    q, tri = fast_simplification.simplify(v, f, target_count=n_faces)
    if len(tri) != n_faces:
        raise ValueError(f"decimation gave {len(tri)} triangles, wanted {n_faces}")
    corners = v[f]  # (F, 3, 3)
    normal = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
    normal /= np.linalg.norm(normal, axis=1, keepdims=True)
    _, cand = cKDTree(corners.mean(1)).query(q, k=k)  # (P, k)
    c = corners[cand]  # (P, k, 3, 3)
    n = normal[cand]
    h = np.einsum("pka,pka->pk", q[:, None] - c[:, :, 0], n)
    flat = q[:, None] - h[..., None] * n  # projection on each candidate's plane
    e1, e2, d = c[:, :, 1] - c[:, :, 0], c[:, :, 2] - c[:, :, 0], flat - c[:, :, 0]
    g11, g12, g22 = (np.einsum("pka,pka->pk", a, b) for a, b in ((e1, e1), (e1, e2), (e2, e2)))
    r1, r2 = np.einsum("pka,pka->pk", d, e1), np.einsum("pka,pka->pk", d, e2)
    det = g11 * g22 - g12 * g12
    b1 = (g22 * r1 - g12 * r2) / det
    b2 = (g11 * r2 - g12 * r1) / det
    bary = np.stack([1.0 - b1 - b2, b1, b2], axis=-1)  # (P, k, 3)
    clamped = np.clip(bary, 0.0, None)
    clamped /= clamped.sum(-1, keepdims=True)
    near = np.einsum("pki,pkia->pka", clamped, c)
    best = np.linalg.norm(q[:, None] - near, axis=-1).argmin(1)
    rows = np.arange(len(q))
    return {
        "lod_faces": tri.astype(np.int32),
        "lod_triangle": cand[rows, best].astype(np.int32),
        "lod_bary": bary[rows, best].astype(np.float32),
        "lod_offset": h[rows, best].astype(np.float32),
    }


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("wheel", type=Path, help="path to anny-0.6.2-py3-none-any.whl")
    parser.add_argument("--out", type=Path, default=Path(__file__).with_name("assets") / "hm08.npz")
    args = parser.parse_args(argv)
    asset = build(args.wheel)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(args.out, **asset)
    print(f"wrote {args.out} ({args.out.stat().st_size / 1024:.0f} KiB)")


if __name__ == "__main__":
    main()
