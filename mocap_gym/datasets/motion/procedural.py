"""Procedural walking, gesturing (waving) and boxing: the no-data fallback motions.

Deterministic functions of their parameters (no randomness unless a ``numpy.random.Generator``
is passed, which only adds small smooth variations). Output: full poses (T, 51) mm/rad of our
skeleton at ``fps``, feet on the floor (z = 0), staying within ±1.5 m of the origin where the
cameras look.

Walking
-------
Sagittal hip, knee and ankle angles follow the normative curves of Perry & Burnfield, *Gait
Analysis: Normal and Pathological Function* (2nd ed., SLACK, 2010, ch. 4-6, the per-phase values;
they agree with Winter, *Biomechanics and Motor Control of Human Movement*, 4th ed., Wiley 2009,
appendix A, within a few degrees). The key points (% of the gait cycle from heel strike → degrees;
hip and knee flexion positive, ankle dorsiflexion positive) are :data:`GAIT_KEY_POINTS`:

============ ======================================================================
hip flexion  0%: 30 (initial contact), 15%: 25, 30%: 10, 50%: −10 (terminal stance),
             62%: 0 (toe off), 75%: 22, 87%: 32 (late swing peak), 100%: 30
knee flexion 0%: 5, 15%: 18 (loading response peak), 40%: 5 (terminal stance),
             62%: 40 (pre-swing), 73%: 60 (initial swing peak), 87%: 25, 100%: 5
ankle dorsi  0%: 0, 7%: −5 (loading response), 30%: 5, 48%: 10 (terminal stance),
             62%: −15 (toe off), 75%: −5, 87%: 0, 100%: 0
============ ======================================================================

Caveat: these key points were entered from the published curves as recalled, not digitised
from the books' tables, and have not been checked against them: check them before relying on
exact values.

They are interpolated by a periodic cubic spline and represented as a 6-harmonic Fourier series
(least squares; residual at the key points under 2°). The right leg runs half a cycle behind the
left. Arms swing opposite to the legs (shoulder flexion ±12° from the opposite hip), elbows
flex about 20°; the pelvis rotates ±4° about the vertical and the upper trunk counter-rotates.
The pelvis height comes from the legs themselves (lowest foot point on the floor), smoothed to
its even harmonics: the bob at twice the stride frequency that results is about ±15-20 mm. The
walking speed is the stance foot's backward speed relative to the pelvis, so feet barely slide.
Path: a circle (default radius 1.2 m, walking anticlockwise) or a straight line through the
origin along −Y.

Sign conventions (:mod:`mocap_gym.body.skeleton`): hip ``rx`` > 0 swings the leg backwards
(so ``rx = −flexion``), knee ``rx`` > 0 flexes, ankle ``rx`` > 0 plantarflexes
(``rx = −dorsiflexion``); shoulder ``rx`` < 0 swings the arm forwards; elbow ``ry`` > 0 flexes.

Gesturing: the right arm rises sideways, the forearm up, waves side to side at 2.5 Hz and comes
down again (period 4 s). Boxing: orthodox guard (left foot forward, body turned 30°, knees
flexed, hands at the chin), alternating left jab and right cross every 0.6 s with trunk rotation,
a small bounce (2.5 Hz) and a side-to-side shuffle (period 2.4 s).
"""

from __future__ import annotations

from functools import cache

import numpy as np

from mocap_gym.body.skeleton import JOINT_INDEX, N_JOINTS

#: Normative sagittal gait key points: % gait cycle → degrees (see module docstring).
GAIT_KEY_POINTS: dict[str, tuple[tuple[float, float], ...]] = {
    "hip_flexion": ((0, 30), (15, 25), (30, 10), (50, -10), (62, 0), (75, 22), (87, 32)),
    "knee_flexion": ((0, 5), (15, 18), (40, 5), (62, 40), (73, 60), (87, 25)),
    "ankle_dorsiflexion": ((0, 0), (7, -5), (30, 5), (48, 10), (62, -15), (75, -5), (87, 0)),
}
N_HARMONICS = 6


@cache
def gait_fourier(name: str) -> np.ndarray:
    """Fourier coefficients (2H+1,) [a0, a1, b1, a2, b2, …] in degrees of a gait curve."""
    from scipy.interpolate import CubicSpline

    pts = np.array(GAIT_KEY_POINTS[name], dtype=np.float64)
    x = np.append(pts[:, 0], 100.0) / 100.0
    y = np.append(pts[:, 1], pts[0, 1])
    spline = CubicSpline(x, y, bc_type="periodic")
    ph = np.linspace(0.0, 1.0, 400, endpoint=False)
    basis = _fourier_basis(ph, N_HARMONICS)
    coef, *_ = np.linalg.lstsq(basis, spline(ph), rcond=None)
    return coef


def _fourier_basis(phase: np.ndarray, h: int) -> np.ndarray:
    cols = [np.ones_like(phase)]
    for k in range(1, h + 1):
        cols += [np.cos(2 * np.pi * k * phase), np.sin(2 * np.pi * k * phase)]
    return np.stack(cols, axis=-1)


def gait_curve(name: str, phase: np.ndarray) -> np.ndarray:
    """A normative gait angle (degrees) at gait-cycle phases (any shape, 1 = one cycle)."""
    phase = np.asarray(phase, dtype=np.float64)
    return _fourier_basis(phase % 1.0, N_HARMONICS) @ gait_fourier(name)


def _smooth_step(x: np.ndarray) -> np.ndarray:
    x = np.clip(x, 0.0, 1.0)
    return x * x * (3 - 2 * x)


def _set(poses: np.ndarray, joint: str, axis: str, values) -> None:
    poses[:, 3 + 3 * JOINT_INDEX[joint] + "xyz".index(axis)] = values


def _add(poses: np.ndarray, joint: str, axis: str, values) -> None:
    poses[:, 3 + 3 * JOINT_INDEX[joint] + "xyz".index(axis)] += values


def arm_angles(body, side: str, d_upper, d_fore) -> tuple[np.ndarray, float]:
    """Shoulder angles (3,) and elbow flexion (rad) that point the upper arm along ``d_upper`` and
    the forearm along ``d_fore`` (world directions with the torso at rest; ``side`` "L"/"R")."""
    from mocap_gym.body.skeleton import matrix_to_euler_zyx
    from mocap_gym.datasets.motion.rotations import _unit, triad

    sk = body.skeleton
    s, e, w = (JOINT_INDEX[side + n] for n in ("Shoulder", "Elbow", "Wrist"))
    rj = sk.rest_joints
    u_up, u_fo = _unit(rj[e] - rj[s]), _unit(rj[w] - rj[e])
    axis = sk.frames[e][:, 1]  # elbow flexion axis at rest
    d1, d2 = _unit(np.asarray(d_upper, float)), _unit(np.asarray(d_fore, float))
    n = np.cross(d1, d2)
    if np.linalg.norm(n) < 1e-3:  # straight arm: keep the rest flexion axis as much as possible
        n = axis - d1 * (axis @ d1)
    g = triad(u_up, axis, d1, _unit(n))
    f0 = g @ u_fo
    a = g @ axis
    theta = float(np.arctan2(np.cross(f0, d2) @ a, f0 @ d2))
    return matrix_to_euler_zyx(g), theta


def _floor_and_bob(body, poses: np.ndarray, cycle_phase: np.ndarray | None, harmonics=(2, 4, 6)):
    """Lift poses so the lowest foot point touches z = 0; if ``cycle_phase`` is given, keep only
    the even harmonics of the per-frame lift (a smooth, periodic pelvis height)."""
    from mocap_gym.datasets.motion.retarget import lowest_foot_point

    low = lowest_foot_point(body, poses)
    lift = -low
    if cycle_phase is not None:
        cols = [np.ones_like(cycle_phase)]
        for k in harmonics:
            cols += [np.cos(2 * np.pi * k * cycle_phase), np.sin(2 * np.pi * k * cycle_phase)]
        b = np.stack(cols, -1)
        coef, *_ = np.linalg.lstsq(b, lift, rcond=None)
        lift = b @ coef
    poses[:, 2] += lift


def _check(n_frames: int, fps: float) -> None:
    if n_frames < 1 or int(n_frames) != n_frames:
        raise ValueError(f"n_frames must be a positive integer, got {n_frames}")
    if not (np.isfinite(fps) and fps > 0):
        raise ValueError(f"fps must be positive, got {fps}")


def walking(
    body,
    n_frames: int,
    fps: float = 60.0,
    cycle_s: float = 1.1,
    path: str = "circle",
    radius_mm: float = 1200.0,
    arm_swing_deg: float = 12.0,
    rng: np.random.Generator | None = None,
) -> np.ndarray:
    """Walking: full poses (n_frames, 51). ``cycle_s``: stride (gait cycle) duration; ``path``:
    ``"circle"`` (radius ``radius_mm``, centred on the origin) or ``"line"`` (along −Y through
    the origin; it leaves ±1.5 m after about 3 m of walking)."""
    _check(n_frames, fps)
    if path not in ("circle", "line"):
        raise ValueError(f"path must be 'circle' or 'line', got {path!r}")
    if not (0.6 <= cycle_s <= 2.0):
        raise ValueError(f"cycle_s must be in [0.6, 2.0] s, got {cycle_s}")
    t = np.arange(n_frames) / fps
    phase0 = 0.0 if rng is None else float(rng.uniform())
    ph = t / cycle_s + phase0
    poses = _walk_angles(body, ph, arm_swing_deg)
    # speed: the stance foot's backward speed relative to the pelvis (10 % → 45 % of stance)
    probe = _walk_angles(body, np.array([0.10, 0.45]), arm_swing_deg)
    probe[:, :3] = body.skeleton.rest_joints[0]
    _, pos = body.forward(probe)
    la = JOINT_INDEX["LAnkle"]
    speed = (pos[1, la, 1] - pos[0, la, 1]) / (0.35 * cycle_s)  # mm/s, +Y is backwards
    poses[:, :3] = body.skeleton.rest_joints[0]
    _floor_and_bob(body, poses, ph)
    dist = speed * t
    if path == "line":
        poses[:, 1] += -(dist - dist[-1] / 2)
    else:
        ang = dist / radius_mm  # anticlockwise seen from above
        heading = ang  # at angle a on the circle, facing tangent
        # position on the circle; start at (radius, 0) walking towards +Y... facing -Y at rest:
        # rotate body by heading + π so it faces the tangent (−sin a, cos a)
        cx, cy = radius_mm * np.cos(ang), radius_mm * np.sin(ang)
        yaw = heading + np.pi
        _rotate_about_root(poses, yaw, cx, cy)
    return poses


def _rotate_about_root(poses: np.ndarray, yaw: np.ndarray, x: np.ndarray, y: np.ndarray) -> None:
    """Turn each pose by ``yaw`` about the vertical (through its root) and move its root to
    (x, y); composes with the root rotation already there."""
    from mocap_gym.body.skeleton import euler_zyx, matrix_to_euler_zyx
    from mocap_gym.datasets.motion.rotations import axis_angle, continuous_euler

    r = axis_angle(np.array([0.0, 0.0, 1.0]), yaw) @ euler_zyx(poses[:, 3:6])
    poses[:, 3:6] = continuous_euler(matrix_to_euler_zyx(r))
    poses[:, 0] = x
    poses[:, 1] = y


def _walk_angles(body, ph: np.ndarray, arm_swing_deg: float) -> np.ndarray:
    poses = np.zeros((len(ph), 3 + 3 * N_JOINTS))
    d = np.deg2rad
    for side, off in (("L", 0.0), ("R", 0.5)):
        hip = d(gait_curve("hip_flexion", ph - off))
        knee = d(gait_curve("knee_flexion", ph - off))
        ankle = d(gait_curve("ankle_dorsiflexion", ph - off))
        sign = 1.0 if side == "L" else -1.0
        _set(poses, side + "Hip", "x", -hip)
        _set(poses, side + "Hip", "y", sign * d(6.0))  # feet under the hips (rest legs spread)
        _set(poses, side + "Knee", "x", knee)
        _set(poses, side + "Ankle", "x", -ankle)
        _set(poses, side + "Ankle", "y", -sign * d(6.0))  # sole back to horizontal
        # arm swings with the opposite leg
        opp = d(gait_curve("hip_flexion", ph - (0.5 - off)))
        mean = np.mean(d(gait_curve("hip_flexion", np.linspace(0, 1, 50, endpoint=False))))
        swing = (opp - mean) / d(21.0) * d(arm_swing_deg)
        sh, el = arm_angles(body, side, (sign * 0.18, 0.0, -1.0), (sign * 0.12, -0.35, -1.0))
        _set(poses, side + "Shoulder", "x", sh[0] - swing)
        _set(poses, side + "Shoulder", "y", sh[1])
        _set(poses, side + "Shoulder", "z", sh[2])
        _set(poses, side + "Elbow", "y", el + 0.5 * swing)
    # pelvis yaw follows the left hip forward; trunk counter-rotates
    yaw = d(4.0) * np.cos(2 * np.pi * ph)
    _set(poses, "Root", "z", -yaw)
    _set(poses, "UpperSpine", "z", 1.5 * yaw)
    return poses


def gesturing(
    body, n_frames: int, fps: float = 60.0, rng: np.random.Generator | None = None
) -> np.ndarray:
    """Waving with the right hand (period 4 s: raise 0.8 s, wave at 2.5 Hz, lower 0.8 s)."""
    _check(n_frames, fps)
    t = np.arange(n_frames) / fps + (0.0 if rng is None else float(rng.uniform(0, 0.5)))
    period = 4.0
    tc = t % period
    up = _smooth_step(tc / 0.8) * (1.0 - _smooth_step((tc - 3.2) / 0.8))
    poses = _rest_stand(body, n_frames)
    rest_sh, rest_el = arm_angles(body, "R", (-0.18, 0.0, -1.0), (-0.12, -0.35, -1.0))
    wave = np.sin(2 * np.pi * 2.5 * (tc - 0.8)) * _smooth_step((tc - 0.8) / 0.3)
    sh_a, el_a = arm_angles(body, "R", (-1.0, -0.25, 0.45), (-0.55, -0.3, 0.8))
    sh_b, el_b = arm_angles(body, "R", (-1.0, -0.25, 0.45), (0.15, -0.3, 1.0))
    mix = 0.5 * (1 + wave)
    sh_up = sh_a[None] * (1 - mix[:, None]) + sh_b[None] * mix[:, None]
    el_up = el_a * (1 - mix) + el_b * mix
    sh = rest_sh[None] * (1 - up[:, None]) + sh_up * up[:, None]
    el = rest_el * (1 - up) + el_up * up
    for k, ax in enumerate("xyz"):
        _set(poses, "RShoulder", ax, sh[:, k])
    _set(poses, "RElbow", "y", el)
    _set(poses, "RWrist", "z", 0.25 * wave * up)
    # weight shift and head turning towards the waving hand
    _set(poses, "Root", "y", np.deg2rad(2.0) * np.sin(2 * np.pi * t / period))
    _set(poses, "Neck", "z", -np.deg2rad(10.0) * up)
    _floor_and_bob(body, poses, None)
    return poses


def _rest_stand(body, n_frames: int) -> np.ndarray:
    poses = np.zeros((n_frames, 3 + 3 * N_JOINTS))
    poses[:, :3] = body.skeleton.rest_joints[0]
    for side, sign in (("L", 1.0), ("R", -1.0)):
        _set(poses, side + "Hip", "y", sign * np.deg2rad(4.0))
        _set(poses, side + "Ankle", "y", -sign * np.deg2rad(4.0))
        sh, el = arm_angles(body, side, (sign * 0.18, 0.0, -1.0), (sign * 0.12, -0.35, -1.0))
        for k, ax in enumerate("xyz"):
            _set(poses, side + "Shoulder", ax, sh[k])
        _set(poses, side + "Elbow", "y", el)
    return poses


def boxing(
    body, n_frames: int, fps: float = 60.0, rng: np.random.Generator | None = None
) -> np.ndarray:
    """Guard, alternating jab (left) and cross (right) every 0.6 s, bounce and shuffle."""
    _check(n_frames, fps)
    t = np.arange(n_frames) / fps + (0.0 if rng is None else float(rng.uniform(0, 0.6)))
    d = np.deg2rad
    poses = np.zeros((n_frames, 3 + 3 * N_JOINTS))
    poses[:, :3] = body.skeleton.rest_joints[0]
    # stance: left leg forward, right back, knees flexed
    _set(poses, "LHip", "x", -d(18.0))
    _set(poses, "LKnee", "x", d(22.0))
    _set(poses, "LAnkle", "x", d(4.0))
    _set(poses, "RHip", "x", d(8.0))
    _set(poses, "RKnee", "x", d(18.0))
    _set(poses, "RAnkle", "x", -d(8.0))
    _set(poses, "BottomSpine", "x", -d(8.0))  # lean forward a little

    # punches: left at 0.0 s, right at 0.6 s of each 1.2 s; a 0.3 s out-and-back bump
    def bump(t0: float) -> np.ndarray:
        x = ((t - t0) % 1.2) / 0.3
        return np.where(x < 1.0, np.sin(np.pi * np.clip(x, 0, 1)) ** 2, 0.0)

    for side, sign, t0 in (("L", 1.0, 0.0), ("R", -1.0, 0.6)):
        g_sh, g_el = arm_angles(body, side, (sign * 0.3, -0.5, -0.8), (-sign * 0.25, -0.35, 0.9))
        p_sh, p_el = arm_angles(body, side, (-sign * 0.12, -1.0, 0.1), (-sign * 0.1, -1.0, 0.12))
        b = bump(t0)
        sh = g_sh[None] * (1 - b[:, None]) + p_sh[None] * b[:, None]
        for k, ax in enumerate("xyz"):
            _set(poses, side + "Shoulder", ax, sh[:, k])
        _set(poses, side + "Elbow", "y", g_el * (1 - b) + p_el * b)
        # the trunk turns into the punch
        _add(poses, "UpperSpine", "z", -sign * d(18.0) * b)
        _add(poses, "BottomSpine", "z", -sign * d(6.0) * b)
    _set(poses, "Neck", "z", d(25.0))  # eyes on the opponent while the body is turned
    # footwork: knees flex and extend at 2.5 Hz, small hops on the extension; shuffle sideways
    flex = (1 - np.cos(2 * np.pi * 2.5 * t)) / 2
    _add(poses, "LKnee", "x", d(6.0) * flex)
    _add(poses, "RKnee", "x", d(6.0) * flex)
    _floor_and_bob(body, poses, None)
    poses[:, 2] += 12.0 * (1 - flex) ** 2
    shuffle = 60.0 * np.sin(2 * np.pi * t / 2.4)
    # the whole body turned 30° (orthodox stance), centred on the origin
    _rotate_about_root(poses, np.full(n_frames, -d(30.0)), shuffle, 0.0 * shuffle)
    return poses


MOTIONS = {"walking": walking, "gesturing": gesturing, "boxing": boxing}
#: Period (s) of each motion at its defaults.
PERIODS = {"walking": 1.1, "gesturing": 4.0, "boxing": 2.4}


def procedural_motion(kind: str, body, n_frames: int, fps: float = 60.0, **kwargs):
    """A :class:`~mocap_gym.datasets.motion.MotionSequence` of procedural ``kind``
    (``"walking"``, ``"gesturing"`` or ``"boxing"``); ``kwargs`` go to that function."""
    from mocap_gym.datasets.motion import MotionSequence

    if kind not in MOTIONS:
        raise ValueError(f"unknown procedural motion {kind!r}; expected one of {sorted(MOTIONS)}")
    poses = MOTIONS[kind](body, n_frames, fps=fps, **kwargs)
    params = {k: v for k, v in kwargs.items() if k != "rng"}
    return MotionSequence(poses, float(fps), "51", f"procedural:{kind}", {"params": params})
