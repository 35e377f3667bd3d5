"""Retargeting a CMU skeleton clip (BVH or ASF/AMC) onto our 16-joint model.

Method
------
1. **Rest alignment.** The CMU rest pose (all rotations zero: a T-pose, Y up) and ours (an
   A-pose, Z up, arms down about 50°) differ. For each of our joints ``j`` we compute once a
   constant rotation ``A_j`` that turns our rest part onto the CMU rest part (axes converted to
   ours): the shortest arc from our rest bone direction to the CMU one (:data:`JOINT_MAP`
   ``span``), for the Root a two-direction fit (hip-to-hip line exact, spine "up" for the tilt);
   leaf parts (hands, feet) inherit their parent's ``A``.
2. **Per frame.** With ``R_b(t)`` the CMU global rotation of the bone driving joint ``j``
   (``source``, its rotation relative to the CMU rest), our part's global rotation is
   ``G_j = W·R_b·Wᵀ·A_j`` (``W``: CMU axes → ours), then corrected by the shortest arc that points
   our bone exactly along the CMU bone (so spine segments that span several CMU bones follow
   their chord). Limb bones map one to one, so bone directions and twists are the CMU ones.
3. **Angles.** ``local_j = G_parentᵀ·G_j``, angles = ZYX Euler of ``C_jᵀ·local_j·C_j``; made
   continuous over time (2π wraps and Euler branch switches removed). For a reduced layout
   (:func:`solve_angles`), joints are solved parent first against the *actual* (reduced) parent:
   elbows and knees by the optimal 1-DOF fit (the angle, about the joint's flexion axis, that
   best points the next bone along its target), wrists and ankles by their 2 Euler angles
   (the third zeroed), and in the 28-DOF layout the BottomSpine by a Kabsch fit of the whole
   torso (UpperSpine, Neck, shoulders), the UpperSpine being frozen.
4. **Translation.** The Root is placed so that our hip-joint midpoint follows the CMU one, scaled
   by the leg-length ratio (our thigh + shin over the CMU's: it maps file units to our mm and
   keeps the feet's travel consistent with the legs, limiting foot skating); then the clip is
   centred horizontally (the cameras look at the origin) and lifted so the feet touch the floor:
   the 5th percentile over frames of the lowest foot-hull point is put at z = 0. A capture floor
   that is tilted in the file's axes (07_01's rises about 55 mm over its 3.5 m) is levelled
   first, from the lower envelope of the foot heights along the path.

Fingers, thumbs and toes are ignored (their channels glitch in some CMU files).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mocap_gym.body.layouts import LAYOUT_TABLE, get_layout
from mocap_gym.body.skeleton import JOINT_INDEX, JOINTS, N_JOINTS, PARENTS
from mocap_gym.datasets.motion.clip import SourceClip
from mocap_gym.datasets.motion.rotations import (
    _unit,
    axis_angle,
    continuous_euler,
    despike_rotations,
    euler_to_local,
    kabsch,
    relative_to_euler,
    shortest_arc,
    triad,
)


@dataclass(frozen=True)
class JointSource:
    """How one of our joints follows the CMU skeleton.

    ``source``: the CMU joint whose global rotation drives our part; ``span``: the CMU joints
    (start, end) whose direction our bone follows, with ``ours`` the matching (start, end) of our
    bone (our joint names, or ``"head"`` for the head marker); None for leaf parts.
    """

    source: str
    span: tuple[str, str] | None = None
    ours: tuple[str, str] | None = None


#: Our joint → the CMU (BVH-named) joints it follows.
JOINT_MAP: dict[str, JointSource] = {
    "Root": JointSource("Hips"),
    "BottomSpine": JointSource("Spine", ("LowerBack", "Spine1"), ("BottomSpine", "UpperSpine")),
    "UpperSpine": JointSource("Spine1", ("Spine1", "Neck1"), ("UpperSpine", "Neck")),
    "Neck": JointSource("Head", ("Neck1", "Head"), ("Neck", "head")),
    "LShoulder": JointSource("LeftArm", ("LeftArm", "LeftForeArm"), ("LShoulder", "LElbow")),
    "LElbow": JointSource("LeftForeArm", ("LeftForeArm", "LeftHand"), ("LElbow", "LWrist")),
    "LWrist": JointSource("LeftHand"),
    "RShoulder": JointSource("RightArm", ("RightArm", "RightForeArm"), ("RShoulder", "RElbow")),
    "RElbow": JointSource("RightForeArm", ("RightForeArm", "RightHand"), ("RElbow", "RWrist")),
    "RWrist": JointSource("RightHand"),
    "LHip": JointSource("LeftUpLeg", ("LeftUpLeg", "LeftLeg"), ("LHip", "LKnee")),
    "LKnee": JointSource("LeftLeg", ("LeftLeg", "LeftFoot"), ("LKnee", "LAnkle")),
    "LAnkle": JointSource("LeftFoot"),
    "RHip": JointSource("RightUpLeg", ("RightUpLeg", "RightLeg"), ("RHip", "RKnee")),
    "RKnee": JointSource("RightLeg", ("RightLeg", "RightFoot"), ("RKnee", "RAnkle")),
    "RAnkle": JointSource("RightFoot"),
}

#: 1-DOF joints: joint → (axis name in the joint frame, the child joint the fit points).
_HINGES = {
    "LElbow": ("ry", "LWrist"),
    "RElbow": ("ry", "RWrist"),
    "LKnee": ("rx", "LAnkle"),
    "RKnee": ("rx", "RAnkle"),
}
_CHILD_HINGE = {"LShoulder": "LElbow", "RShoulder": "RElbow", "LHip": "LKnee", "RHip": "RKnee"}
_TORSO = ("UpperSpine", "Neck", "LShoulder", "RShoulder")


@dataclass(frozen=True)
class RetargetResult:
    """Output of :func:`retarget_clip`.

    ``poses`` (T, 51) mm/rad (in the requested layout, other DOF 0); ``full_poses`` (T, 51) the
    unreduced 51-DOF solution; ``targets`` (T, 16, 3, 3) the global part rotations aimed at;
    ``scale`` mm per file unit applied to translations; ``source_height_mm`` the CMU skeleton's
    rest height (file units × ``unit_mm``); ``layout`` name; ``floor_tilt_deg`` the capture
    floor's tilt removed (:func:`_level_floor`).
    """

    poses: np.ndarray
    full_poses: np.ndarray
    targets: np.ndarray
    scale: float
    source_height_mm: float
    layout: str
    floor_tilt_deg: float = 0.0


def _our_point(body, name: str) -> np.ndarray:
    if name == "head":
        return body.marker_rest[2]
    return body.skeleton.rest_joints[JOINT_INDEX[name]]


def _check_clip(clip: SourceClip) -> None:
    need = {"Hips", "LeftUpLeg", "RightUpLeg"}
    for js in JOINT_MAP.values():
        need.add(js.source)
        if js.span:
            need.update(js.span)
    missing = sorted(n for n in need if n not in clip.names)
    if missing:
        raise ValueError(
            f"{clip.source}: cannot retarget, the skeleton lacks CMU joints {missing} "
            f"(it has {list(clip.names)})"
        )


def rest_alignment(clip: SourceClip, body) -> np.ndarray:
    """(16, 3, 3): per joint the rotation ``A_j`` from our rest part to the CMU rest part."""
    _check_clip(clip)
    w = clip.to_world
    rest = clip.rest_positions() @ w.T
    ix = clip.index
    out = np.empty((N_JOINTS, 3, 3))
    rj = body.skeleton.rest_joints
    for j, name in enumerate(JOINTS):
        js = JOINT_MAP[name]
        if name == "Root":
            out[j] = triad(
                rj[JOINT_INDEX["LHip"]] - rj[JOINT_INDEX["RHip"]],
                rj[JOINT_INDEX["UpperSpine"]] - rj[0],
                rest[ix("LeftUpLeg")] - rest[ix("RightUpLeg")],
                rest[ix("Spine1")] - rest[ix("Hips")],
            )
        elif js.span is None:
            out[j] = out[PARENTS[j]]
        else:
            u = _our_point(body, js.ours[1]) - _our_point(body, js.ours[0])
            v = rest[ix(js.span[1])] - rest[ix(js.span[0])]
            out[j] = shortest_arc(u, v)
    return out


def target_rotations(
    clip: SourceClip, body, max_speed: float | None = 40.0
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Global part rotations our joints should take, (T, 16, 3, 3), plus the CMU FK in our axes:
    positions (T, J, 3) (file units) and rotations (T, J, 3, 3).

    ``max_speed`` (rad/s): glitches faster than that are repaired
    (:func:`~.rotations.despike_rotations`); None keeps the rotations as they are.
    """
    align = rest_alignment(clip, body)
    w = clip.to_world
    rot, pos = clip.forward()
    rot = np.einsum("ab,tjbc,dc->tjad", w, rot, w)
    pos = pos @ w.T
    t = clip.n_frames
    g = np.empty((t, N_JOINTS, 3, 3))
    for j, name in enumerate(JOINTS):
        js = JOINT_MAP[name]
        g0 = rot[:, clip.index(js.source)] @ align[j]
        if js.span is not None:
            u = _our_point(body, js.ours[1]) - _our_point(body, js.ours[0])
            cur = g0 @ _unit(u)
            tgt = pos[:, clip.index(js.span[1])] - pos[:, clip.index(js.span[0])]
            g0 = shortest_arc(cur, tgt) @ g0
        g[:, j] = g0
    if max_speed is not None:
        g, _ = despike_rotations(g, clip.fps, max_speed=max_speed)
    return g, pos, rot


def _hinge_angle(axis: np.ndarray, u: np.ndarray, f: np.ndarray) -> np.ndarray:
    """Angle about unit ``axis`` (3,) that best turns ``u`` (3,) towards ``f`` (T, 3)."""
    up = u - axis * (u @ axis)
    fp = f - axis * (f @ axis)[:, None]
    return np.arctan2(np.cross(up, fp) @ axis, fp @ up)


def _twist_for_hinge(
    g_parent: np.ndarray, g_hinge: np.ndarray, j: int, hinge: str, sk, ramp=(0.03, 0.12)
) -> np.ndarray:
    """Twist the parent's target (T, 3, 3) about its own bone so that the 1-DOF joint ``hinge``
    can point the next bone exactly along its target (the hinge axis must make the same angle
    with the next bone as at rest). The smallest such twist is taken; near a straight limb, where
    the twist is undetermined, it fades to none (``ramp``: the range of the solvability measure
    over which it fades in)."""
    rj = sk.rest_joints
    h = JOINT_INDEX[hinge]
    k = "xyz".index(_HINGES[hinge][0][1])
    a_k = sk.frames[h][:, k]
    u_bone = _unit(rj[h] - rj[j])
    u_next = _unit(rj[JOINT_INDEX[_HINGES[hinge][1]]] - rj[h])
    c = a_k @ u_next
    t_dir = g_parent @ u_bone  # (T, 3)
    s = g_hinge @ u_next
    a0 = g_parent @ a_k
    ta = np.einsum("ta,ta->t", t_dir, a0)
    ts = np.einsum("ta,ta->t", t_dir, s)
    d = ta * ts
    a = np.einsum("ta,ta->t", a0, s) - d
    b = np.einsum("ta,ta->t", np.cross(t_dir, a0), s)
    rho = np.hypot(a, b)
    psi = np.arctan2(b, a)
    ratio = np.clip((c - d) / np.maximum(rho, 1e-12), -1.0, 1.0)
    off = np.arccos(ratio)
    phi1 = np.angle(np.exp(1j * (psi + off)))
    phi2 = np.angle(np.exp(1j * (psi - off)))
    phi = np.where(np.abs(phi1) < np.abs(phi2), phi1, phi2)
    w = np.clip((rho - ramp[0]) / (ramp[1] - ramp[0]), 0.0, 1.0)
    return axis_angle(t_dir, phi * w) @ g_parent


#: The 51-DOF table with the elbows and knees as the model's hinges (:func:`hinge_poses`).
HINGE_TABLE: dict[str, str] = {
    **LAYOUT_TABLE["51"],
    **{joint: axis for joint, (axis, _) in _HINGES.items()},
}


def solve_angles(
    targets: np.ndarray, body, layout: str = "51", table: dict[str, str] | None = None
) -> np.ndarray:
    """Joint angles (T, 16, 3) rad of ``layout`` approaching global part rotations (T, 16, 3, 3).

    Parent first; each joint against its actual (already reduced) parent. DOF outside the layout
    are 0. See the module docstring for the reduced joints. ``table`` (joint → axes) replaces
    the layout's table (e.g. :data:`HINGE_TABLE`).
    """
    table = LAYOUT_TABLE[get_layout(layout).name] if table is None else table
    sk = body.skeleton
    c = sk.frames
    rj = sk.rest_joints
    t = targets.shape[0]
    ang = np.zeros((t, N_JOINTS, 3))
    actual = np.empty_like(targets)
    for j, name in enumerate(JOINTS):
        p = PARENTS[j]
        gp = actual[:, p] if p >= 0 else np.broadcast_to(np.eye(3), (t, 3, 3))
        axes = table.get(name, "").split()
        tgt = targets[:, j]
        if name == "BottomSpine" and "UpperSpine" not in table:
            # torso fit: the frozen UpperSpine makes the BottomSpine carry the whole torso
            pts = np.array([rj[JOINT_INDEX[n]] - rj[j] for n in _TORSO])
            # target positions of the torso points relative to BottomSpine, 51-DOF chain
            us = JOINT_INDEX["UpperSpine"]
            q = [np.broadcast_to(tgt @ (rj[us] - rj[j]), (t, 3))]
            for n in _TORSO[1:]:
                q.append(q[0] + targets[:, us] @ (rj[JOINT_INDEX[n]] - rj[us]))
            tgt = kabsch(np.broadcast_to(pts, (t, *pts.shape)), np.stack(q, axis=1))
        hinge = _CHILD_HINGE.get(name)
        if hinge is not None and table.get(hinge) == _HINGES[hinge][0] and len(axes) == 3:
            tgt = _twist_for_hinge(tgt, targets[:, JOINT_INDEX[hinge]], j, hinge, sk)
        local = np.swapaxes(gp, -1, -2) @ tgt
        if len(axes) == 3:
            a = relative_to_euler(c[j : j + 1], local[:, None])[:, 0]
        elif name in _HINGES and axes == [_HINGES[name][0]]:
            k = "xyz".index(_HINGES[name][0][1])
            axis = c[j][:, k]
            child = JOINT_INDEX[_HINGES[name][1]]
            u = _unit(rj[child] - rj[j])
            a = np.zeros((t, 3))
            a[:, k] = _hinge_angle(axis, u, local @ u)
        elif axes:
            a = relative_to_euler(c[j : j + 1], local[:, None])[:, 0]
            keep = np.array(["r" + x in axes for x in "xyz"])
            a = np.where(keep, a, 0.0)
        else:
            a = np.zeros((t, 3))
        ang[:, j] = a
        actual[:, j] = gp @ euler_to_local(c[j : j + 1], a[:, None])[:, 0]
    return continuous_euler(ang)


def leg_length(points: np.ndarray, hip: int, knee: int, ankle: int) -> float:
    return float(
        np.linalg.norm(points[knee] - points[hip]) + np.linalg.norm(points[ankle] - points[knee])
    )


def retarget_clip(
    clip: SourceClip,
    body,
    layout: str = "51",
    center: bool = True,
    floor: bool = True,
    floor_percentile: float = 5.0,
    max_speed: float | None = 40.0,
    level: bool = True,
) -> RetargetResult:
    """Retarget ``clip`` onto ``body`` (a :class:`~mocap_gym.body.mesh.BodyModel`).

    Returns a :class:`RetargetResult`; ``poses`` are full poses (T, 51) mm/rad in ``layout``.
    """
    lay = get_layout(layout)
    targets, pos, _ = target_rotations(clip, body, max_speed=max_speed)
    rest = clip.rest_positions()
    ix = clip.index
    rj = body.skeleton.rest_joints
    ours = 0.5 * (
        leg_length(rj, *(JOINT_INDEX[n] for n in ("LHip", "LKnee", "LAnkle")))
        + leg_length(rj, *(JOINT_INDEX[n] for n in ("RHip", "RKnee", "RAnkle")))
    )
    theirs = 0.5 * (
        leg_length(rest, ix("LeftUpLeg"), ix("LeftLeg"), ix("LeftFoot"))
        + leg_length(rest, ix("RightUpLeg"), ix("RightLeg"), ix("RightFoot"))
    )
    scale = ours / theirs
    # Root position: our hip midpoint follows the CMU one.
    mid_cmu = 0.5 * (pos[:, ix("LeftUpLeg")] + pos[:, ix("RightUpLeg")]) * scale
    mid_ours = 0.5 * (rj[JOINT_INDEX["LHip"]] + rj[JOINT_INDEX["RHip"]]) - rj[0]

    full = np.zeros((clip.n_frames, 3 + 3 * N_JOINTS))
    full_ang = solve_angles(targets, body, "51")
    root_rot = euler_to_local(body.skeleton.frames[:1], full_ang[:, :1])[:, 0]
    full[:, :3] = mid_cmu - root_rot @ mid_ours
    full[:, 3:] = full_ang.reshape(len(full), -1)
    tilt_deg = 0.0
    if level:
        full, tilt_deg = _level_floor(body, full)
    shift = np.zeros(3)
    if center:
        xy = full[:, :2]
        shift[:2] = -0.5 * (xy.min(0) + xy.max(0))
    if floor:
        shift[2] = -np.percentile(lowest_foot_point(body, full), floor_percentile)
    full[:, :3] += shift
    poses = full if lay.name == "51" else reduce_poses(full, body, lay.name)
    src_h = rest[:, 1].max() - rest[:, 1].min()
    ends = clip.end_sites[~np.isnan(clip.end_sites[:, 0])]
    if len(ends):
        tips = rest[~np.isnan(clip.end_sites[:, 0])] + ends
        src_h = max(rest[:, 1].max(), tips[:, 1].max()) - min(rest[:, 1].min(), tips[:, 1].min())
    return RetargetResult(
        poses=poses,
        full_poses=full,
        targets=targets,
        scale=float(scale),
        source_height_mm=float(src_h * clip.unit_mm),
        layout=lay.name,
        floor_tilt_deg=tilt_deg,
    )


def _level_floor(body, full: np.ndarray, min_extent: float = 800.0, max_deg: float = 5.0):
    """Level a capture floor that is slightly tilted in the source's axes.

    Fits the plane z = a·x + b·y + c to the lower envelope of the lowest foot point over the
    root's horizontal position (iterated least squares on the frames whose residual is in the
    lowest 30 %), and turns the whole motion so that plane becomes horizontal. Skipped when the
    root covers less than ``min_extent`` mm (the slope is undetermined) or the tilt exceeds
    ``max_deg`` (not a floor artefact). Returns the poses and the tilt removed (degrees).
    """
    xy = full[:, :2] - full[:, :2].mean(0)
    _, _, vt = np.linalg.svd(xy, full_matrices=False)
    proj = xy @ vt.T  # coordinates along the path's principal directions
    axes = [k for k in range(2) if np.ptp(proj[:, k]) >= min_extent]  # slopes we can measure
    if not axes:
        return full, 0.0
    low = lowest_foot_point(body, full)
    a = np.column_stack([proj[:, axes], np.ones(len(xy))])
    keep = np.ones(len(xy), dtype=bool)
    for _ in range(4):
        c, *_ = np.linalg.lstsq(a[keep], low[keep], rcond=None)
        res = low - a @ c
        keep = res <= np.percentile(res, 30)
    slope_pc = np.zeros(2)
    slope_pc[axes] = c[: len(axes)]
    coef = vt.T @ slope_pc  # d low / d (x, y)
    normal = _unit(np.array([-coef[0], -coef[1], 1.0]))
    tilt = float(np.degrees(np.arccos(normal[2])))
    if tilt > max_deg or tilt < 1e-3:
        return full, 0.0
    r = shortest_arc(normal, np.array([0.0, 0.0, 1.0]))
    out = full.copy()
    out[:, :3] = full[:, :3] @ r.T
    root = r @ euler_to_local(body.skeleton.frames[:1], full[:, None, 3:6])[:, 0]
    out[:, 3:6] = continuous_euler(relative_to_euler(body.skeleton.frames[:1], root[:, None])[:, 0])
    return out, tilt


def reduce_poses(full_poses: np.ndarray, body, layout: str) -> np.ndarray:
    """Full 51-DOF poses (T, 51) → the closest poses of ``layout`` (T, 51; other DOF 0).

    Not a plain :meth:`~mocap_gym.body.layouts.DofLayout.project` (which zeroes the dropped
    angles): each joint is re-solved against its reduced parent (see :func:`solve_angles`), so
    the 39-DOF motion keeps the 51-DOF bone directions wherever a hinge allows.
    """
    lay = get_layout(layout)
    full = np.asarray(full_poses, dtype=np.float64)
    if lay.name == "51":
        return full.copy()
    return lay.project(_resolved(full, body, LAYOUT_TABLE[lay.name]))


def _resolved(full: np.ndarray, body, table: dict[str, str]) -> np.ndarray:
    """``full`` (T, 51) with every joint's angles re-solved by :func:`solve_angles` on ``table``
    against the poses' own part rotations; the root translation is kept."""
    rot, _ = body.forward(full)
    out = full.copy()
    out[:, 3:] = solve_angles(rot, body, table=table).reshape(len(full), -1)
    return out


def hinge_poses(full_poses: np.ndarray, body) -> np.ndarray:
    """Full poses (T, 51) re-solved with the elbows and knees as hinges (:data:`HINGE_TABLE`).

    A CMU elbow or knee carries three rotation channels; the model's is a hinge (elbow ``ry``,
    knee ``rx``, as in every layout of Table 1). A bend about another axis moves the wrist
    (ankle) in a way the 39- and 28-DOF models cannot follow by any search. Here the shoulder
    (hip) takes the twist that lets the hinge point the forearm (shin) exactly along its bone
    (:func:`_twist_for_hinge`), the hinge takes the flexion, and the wrist (ankle) keeps the
    hand's (foot's) rotation with its three angles. Joint positions, hence the markers of
    eq. 20, are unchanged wherever the limb is bent enough for the twist to be defined (it fades
    out towards a straight limb); what changes is that every layout can reach them.
    """
    return _resolved(np.asarray(full_poses, dtype=np.float64), body, HINGE_TABLE)


def retarget(clip: SourceClip, body, layout: str = "51", **kwargs) -> np.ndarray:
    """Retarget ``clip`` onto ``body``: full poses (T, 51) mm/rad in ``layout``.

    Keyword arguments go to :func:`retarget_clip`.
    """
    return retarget_clip(clip, body, layout=layout, **kwargs).poses


def lowest_foot_point(body, full_poses: np.ndarray) -> np.ndarray:
    """(T,) mm: the lowest point of either foot's hull (tracking-model part) per frame."""
    rot, pos = body.forward(full_poses)
    pm = body.parts_model
    rest = body.skeleton.rest_joints
    low = np.full(len(full_poses), np.inf)
    for name in ("LAnkle", "RAnkle"):
        j = JOINT_INDEX[name]
        z = np.einsum("nb,pb->np", rot[:, j, 2], pm.points[j] - rest[j]) + pos[:, j, 2:3]
        low = np.minimum(low, z.min(1))
    return low


def is_tpose(clip: SourceClip, frame: int = 0, tol_deg: float = 25.0) -> bool:
    """True when ``frame`` shows a T-pose: both upper arms and forearms within ``tol_deg`` of the
    horizontal lateral line. CMU "cgspeed" BVH files prepend such a frame."""
    try:
        names = [("LeftArm", "LeftForeArm", "LeftHand"), ("RightArm", "RightForeArm", "RightHand")]
        idx = [[clip.index(n) for n in chain] for chain in names]
    except KeyError:
        return False
    _, pos = clip.forward(np.array([frame]))
    pos = pos[0]
    lateral = _unit(pos[idx[0][0]] - pos[idx[1][0]])
    cos = np.cos(np.deg2rad(tol_deg))
    for side, chain in zip((1.0, -1.0), idx, strict=True):
        for a, b in ((chain[0], chain[1]), (chain[1], chain[2])):
            if _unit(pos[b] - pos[a]) @ lateral * side < cos:
                return False
    return True


__all__ = [
    "HINGE_TABLE",
    "JOINT_MAP",
    "JointSource",
    "RetargetResult",
    "axis_angle",
    "hinge_poses",
    "is_tpose",
    "lowest_foot_point",
    "reduce_poses",
    "rest_alignment",
    "retarget",
    "retarget_clip",
    "solve_angles",
    "target_rotations",
]
