"""HumanEva-I loader, for users who have the data (it needs a licence from its owners).

    L. Sigal, A. O. Balan, M. J. Black, "HumanEva: Synchronized video and motion capture dataset
    and baseline algorithm for evaluation of articulated human motion", IJCV 87(4), 2010.

Layout read (``root`` holds the subject folders)::

    S{1..4}/Mocap_Data/{Action}_{Trial}.c3d          markers, mm, 120 Hz (or .mat, see below)
    S{1..4}/Image_Data/{Action}_{Trial}_({cam}).avi  video, 60 Hz, cam in C1..C3, BW1..BW4
    S{1..4}/Sync_Data/{Action}_{Trial}_({cam}).ofs   "im_st mc_st mc_sc"
    S{1..4}/Calibration_Data/{cam}.cal               Bouguet camera (mocap_gym.cameras)
    S{1..4}/Background/...({cam}).avi                empty-scene video per camera (searched)

**Synchronisation.** The ``.ofs`` numbers map a video frame to a mocap frame,
``mocap = mc_st + (image - im_st) * mc_sc``, both counted from 1 as in HumanEva's MATLAB code
(``ofs_index_base=1``; OpenCV's 0-based video frame ``f`` is image ``f + 1``, mocap frame ``m`` is
row ``m - 1`` of the C3D data). The fractional mocap frame is linearly interpolated. The first
camera is the reference: sequence frame ``k`` is its video frame ``start_frame + k``; each other
camera shows the video frame whose own ``.ofs`` maps nearest to the same mocap time. The sequence
ends where any camera's video ends. Frames whose mocap falls outside the recording or has an
invalid joint get ``valid = False`` and NaN markers.

**Frame 6.** The first frames of every HumanEva video are duplicates (a codec artefact), so the
sequence starts at 0-based video frame ``start_frame = 6`` (HumanEva-I's evaluation protocol); invalid mocap frames stay in
the sequence (the tracker still has to pass them) but do not count in the error.

**Virtual joints.** HumanEva's official code derives its 15 virtual joints from the raw markers
through a per-subject body model (the ``.mp`` files and conic-limb parameters of its MATLAB
toolbox). That model is not reimplemented here. Two sources are accepted instead:

1. a ``.mat`` file (``Mocap_Data/{Action}_{Trial}.mat``) holding the 15 joints already computed
   (e.g. exported with the official toolbox): an array of shape (T, 15, 3) or (T, 45) in mm under
   one of :data:`MAT_JOINT_KEYS`, in the order of :data:`mocap_gym.body.skeleton.MARKERS` or in the
   order named by a ``joint_names`` entry; optional ``valid`` (T,) and ``rate`` (Hz). These are
   exact (whatever the export holds);
2. raw markers (a ``.c3d`` file, or a ``.mat`` with ``Markers`` (T, M, 3) and ``MarkerNames``),
   turned into joints by :data:`JOINT_RULES`: a documented **approximation** from Vicon Plug-in-
   Gait-style marker names (a ``"Subject:"`` label prefix is ignored): head = centre of the four
   head markers, thorax = midpoint of C7 and CLAV, shoulders = acromion markers (LSHO/RSHO, a few
   cm above the joint centre), elbows/knees/ankles = the lateral marker, or the midpoint of lateral
   and medial markers where a medial one exists, wrists = midpoint of the two wrist-bar markers,
   hips = Harrington et al. (J. Biomech. 40, 2007) regression from the ASIS/PSIS markers, pelvis =
   midpoint of the hips. Expect offsets of a few centimetres from the official virtual joints,
   so errors computed on these are not comparable with published HumanEva numbers. Pass
   ``joint_rules`` to use other marker names.

**Masks.** Foreground by background subtraction (:class:`mocap_gym.datasets.synthetic.background.
BackgroundModel`, the paper's per-pixel colour model) fitted on up to ``background_frames``
frames of the camera's background video. Frames are decoded on demand (sequential reads are
fast; a jump seeks); the last ``cache_size`` frames are cached.
"""

from __future__ import annotations

import math
import os
from collections import OrderedDict
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from mocap_gym._values import integer, real_array, real_number
from mocap_gym.body.skeleton import MARKERS
from mocap_gym.datasets.formats.video import VideoReader
from mocap_gym.datasets.sequence import Sequence, lru_get
from mocap_gym.datasets.synthetic.background import BackgroundModel

__all__ = [
    "ACTIONS",
    "CAMERAS",
    "JOINT_RULES",
    "MAT_JOINT_KEYS",
    "HumanEvaSequence",
    "Mocap",
    "harrington_hips",
    "load_humaneva",
    "read_mocap",
    "read_ofs",
    "virtual_joints",
]

ACTIONS = ("Walking", "Jog", "ThrowCatch", "Gestures", "Box", "Combo")
CAMERAS = ("C1", "C2", "C3", "BW1", "BW2", "BW3", "BW4")
#: Keys of a ``.mat`` export searched (case-insensitively) for precomputed 15-joint arrays.
MAT_JOINT_KEYS = ("virtual_joints", "joints", "joints3d", "poses_3d", "pose_3d")
_MAT_MARKER_KEYS = ("markers",)
_MAT_NAME_KEYS = ("markernames", "marker_names", "labels", "names")
MOCAP_RATE = 120.0

#: Per virtual joint, alternative rules tried in order (the first whose markers all exist in the
#: file is used): ``("mean", labels)`` is the mean of those markers; ``("hip", "L"|"R")`` the
#: Harrington hip centre from LASI, RASI and LPSI+RPSI (or SACR); ``("joints", names)`` the mean
#: of other virtual joints (computed first).
JOINT_RULES: dict[str, tuple[tuple[str, Any], ...]] = {
    "pelvis": (("joints", ("l_hip", "r_hip")),),
    "thorax": (("mean", ("C7", "CLAV")), ("mean", ("C7",)), ("mean", ("CLAV",))),
    "head": (("mean", ("LFHD", "RFHD", "LBHD", "RBHD")), ("mean", ("LFHD", "RFHD"))),
    "l_shoulder": (("mean", ("LSHO",)),),
    "l_elbow": (("mean", ("LELB", "LELM")), ("mean", ("LELB",))),
    "l_wrist": (("mean", ("LWRA", "LWRB")), ("mean", ("LWRA",))),
    "r_shoulder": (("mean", ("RSHO",)),),
    "r_elbow": (("mean", ("RELB", "RELM")), ("mean", ("RELB",))),
    "r_wrist": (("mean", ("RWRA", "RWRB")), ("mean", ("RWRA",))),
    "l_hip": (("hip", "L"),),
    "l_knee": (("mean", ("LKNE", "LKNM")), ("mean", ("LKNE",))),
    "l_ankle": (("mean", ("LANK", "LMED")), ("mean", ("LANK",))),
    "r_hip": (("hip", "R"),),
    "r_knee": (("mean", ("RKNE", "RKNM")), ("mean", ("RKNE",))),
    "r_ankle": (("mean", ("RANK", "RMED")), ("mean", ("RANK",))),
}


# ----------------------------------------------------------------------------------- files
def read_ofs(path: str | os.PathLike[str]) -> tuple[float, float, float]:
    """``(im_st, mc_st, mc_sc)`` of a HumanEva ``.ofs`` sync file; ValueError naming the file."""
    p = Path(path)
    try:
        tokens = p.read_text(encoding="ascii", errors="replace").split()
    except OSError as exc:
        raise ValueError(f"{p}: cannot read sync file ({exc})") from exc
    if len(tokens) != 3:
        raise ValueError(f"{p}: a .ofs file holds 3 numbers (im_st mc_st mc_sc), got {len(tokens)}")
    try:
        im_st, mc_st, mc_sc = (float(t) for t in tokens)
    except ValueError as exc:
        raise ValueError(f"{p}: every entry of a .ofs file must be a number ({exc})") from exc
    if not (math.isfinite(im_st) and math.isfinite(mc_st)):
        raise ValueError(f"{p}: im_st and mc_st must be finite frame numbers, got {tokens[:2]}")
    if not (math.isfinite(mc_sc) and mc_sc > 0):
        raise ValueError(f"{p}: mc_sc (mocap frames per video frame) must be > 0, got {mc_sc}")
    return im_st, mc_st, mc_sc


class Mocap:
    """A mocap recording: ``joints`` (T, 15, 3) mm (NaN = invalid) at ``rate`` Hz, its
    ``source`` file and ``method`` ("precomputed" or "markers")."""

    def __init__(self, joints: np.ndarray, rate: float, source: Path, method: str) -> None:
        self.joints, self.rate, self.source, self.method = joints, rate, source, method


def _strip_label(label: str) -> str:
    return label.rsplit(":", 1)[-1].strip().upper()


def harrington_hips(lasi: np.ndarray, rasi: np.ndarray, psis_mid: np.ndarray) -> tuple:
    """Hip joint centres (left, right), (..., 3) mm, from the ASIS markers and the PSIS midpoint.

    Harrington et al. 2007 regression in the pelvis frame (origin mid-ASIS, x anterior, y
    superior, z right): ``x = -0.24 PD - 9.9``, ``y = -0.30 PW - 10.9``, ``z = ±(0.33 PW + 7.3)``
    (mm), PW the inter-ASIS width, PD the mid-ASIS to mid-PSIS depth.
    """
    mid = (lasi + rasi) / 2
    zr = rasi - lasi
    pw = np.linalg.norm(zr, axis=-1, keepdims=True)
    z = zr / pw
    fwd = mid - psis_mid
    x = fwd - np.sum(fwd * z, axis=-1, keepdims=True) * z
    pd = np.linalg.norm(fwd, axis=-1, keepdims=True)
    x = x / np.linalg.norm(x, axis=-1, keepdims=True)
    y = np.cross(z, x)
    ax, ay, az = -0.24 * pd - 9.9, -0.30 * pw - 10.9, 0.33 * pw + 7.3
    left = mid + ax * x + ay * y - az * z
    right = mid + ax * x + ay * y + az * z
    return left, right


def virtual_joints(
    points: np.ndarray,
    labels: tuple[str, ...] | list[str],
    rules: Mapping[str, tuple[tuple[str, Any], ...]] | None = None,
    source: str = "<markers>",
) -> np.ndarray:
    """The 15 virtual joints (T, 15, 3) mm from raw markers (T, M, 3) mm named by ``labels``.

    ``rules`` defaults to :data:`JOINT_RULES`. A joint is NaN in frames where a marker it uses is
    NaN. Raises ValueError (naming ``source``) when no rule of a joint finds its markers.
    """
    rules = JOINT_RULES if rules is None else rules
    names = [_strip_label(s) for s in labels]
    index = {n: i for i, n in enumerate(names)}
    missing_joints = [j for j in MARKERS if j not in rules]
    if missing_joints:
        raise ValueError(f"joint rules lack {missing_joints}")
    out: dict[str, np.ndarray] = {}

    def marker(n: str) -> np.ndarray:
        return points[:, index[n]]

    def try_rule(kind: str, arg: Any) -> np.ndarray | None:
        if kind == "mean":
            if all(n in index for n in arg):
                return np.mean([marker(n) for n in arg], axis=0)
            return None
        if kind == "hip":
            if not {"LASI", "RASI"} <= index.keys():
                return None
            if {"LPSI", "RPSI"} <= index.keys():
                psis = (marker("LPSI") + marker("RPSI")) / 2
            elif "SACR" in index:
                psis = marker("SACR")
            else:
                return None
            left, right = harrington_hips(marker("LASI"), marker("RASI"), psis)
            return left if arg == "L" else right
        if kind == "joints":
            return None  # second pass
        raise ValueError(f"unknown joint rule kind {kind!r}")

    with np.errstate(invalid="ignore"):
        for j in MARKERS:
            for kind, arg in rules[j]:
                if kind == "joints":
                    continue
                v = try_rule(kind, arg)
                if v is not None:
                    out[j] = v
                    break
        for j in MARKERS:
            if j in out:
                continue
            for kind, arg in rules[j]:
                if kind == "joints" and all(a in out for a in arg):
                    out[j] = np.mean([out[a] for a in arg], axis=0)
                    break
    missing = [j for j in MARKERS if j not in out]
    if missing:
        need = {j: [a for _, a in rules[j]] for j in missing}
        raise ValueError(
            f"{source}: cannot compute virtual joints {missing}: none of their marker sets "
            f"{need} is in the file's labels {sorted(index)}; pass joint_rules for this marker set"
        )
    return np.stack([out[j] for j in MARKERS], axis=1)


def _mat_get(mat: dict, keys: tuple[str, ...]) -> tuple[str, Any] | tuple[None, None]:
    lower = {k.lower(): k for k in mat if not k.startswith("__")}
    for k in keys:
        if k in lower:
            return lower[k], mat[lower[k]]
    return None, None


def read_mocap(
    path: str | os.PathLike[str],
    joint_rules: Mapping[str, tuple[tuple[str, Any], ...]] | None = None,
) -> Mocap:
    """Mocap joints from a ``.c3d`` or ``.mat`` file (see the module docstring)."""
    p = Path(path)
    if p.suffix.lower() == ".c3d":
        from mocap_gym.datasets.formats.c3d import read_c3d

        c = read_c3d(p)
        joints = virtual_joints(c.points, c.labels, joint_rules, source=str(p))
        rate = c.rate if c.rate else MOCAP_RATE  # 0: the file does not say
        return Mocap(
            joints, real_number(rate, f"{p}: POINT:RATE (Hz)", positive=True), p, "markers"
        )
    if p.suffix.lower() != ".mat":
        raise ValueError(f"{p}: mocap must be a .c3d or .mat file")
    import scipy.io

    try:
        mat = scipy.io.loadmat(p, squeeze_me=True)
    except Exception as exc:
        raise ValueError(f"{p}: unreadable .mat file ({exc})") from exc
    _, rate = _mat_get(mat, ("rate", "fps", "frame_rate"))
    rate = MOCAP_RATE if rate is None else real_number(rate, f"{p}: 'rate' (Hz)", positive=True)
    key, arr = _mat_get(mat, MAT_JOINT_KEYS)
    if key is not None:
        a = real_array(arr, f"{p}: {key!r} (mm; NaN = invalid)", allow_nan=True)
        if a.ndim == 2 and a.shape[1] == 3 * len(MARKERS):
            a = a.reshape(len(a), len(MARKERS), 3)
        if a.ndim != 3 or a.shape[1:] != (len(MARKERS), 3):
            raise ValueError(f"{p}: {key!r} must be (T, 15, 3) or (T, 45) mm, got {a.shape}")
        _, jn = _mat_get(mat, ("joint_names",))
        if jn is not None:
            jn = [str(s).strip().lower() for s in np.atleast_1d(jn)]
            if sorted(jn) != sorted(MARKERS):
                raise ValueError(f"{p}: 'joint_names' {jn} must be a permutation of {MARKERS}")
            a = a[:, [jn.index(m) for m in MARKERS]]
        _, valid = _mat_get(mat, ("valid",))
        if valid is not None:
            valid = _flags(valid, f"{p}: 'valid'")
            if valid.shape != (len(a),):
                raise ValueError(f"{p}: 'valid' must be ({len(a)},), got {valid.shape}")
            a = a.copy()
            a[~valid] = np.nan
        return Mocap(a, rate, p, "precomputed")
    mkey, markers = _mat_get(mat, _MAT_MARKER_KEYS)
    nkey, names = _mat_get(mat, _MAT_NAME_KEYS)
    if mkey is None or nkey is None:
        keys = sorted(k for k in mat if not k.startswith("__"))
        raise ValueError(
            f"{p}: expected 15 joints under one of {MAT_JOINT_KEYS}, or 'Markers' (T, M, 3) with "
            f"'MarkerNames'; the file holds {keys}"
        )
    m = real_array(markers, f"{p}: {mkey!r} (mm)", allow_nan=True)
    labels = [str(s) for s in np.atleast_1d(names)]
    if m.ndim != 3 or m.shape[2] != 3 or m.shape[1] != len(labels):
        raise ValueError(
            f"{p}: {mkey!r} must be (T, {len(labels)}, 3) for {len(labels)} names, got {m.shape}"
        )
    m = np.where(np.all(m == 0, axis=-1, keepdims=True), np.nan, m)
    return Mocap(virtual_joints(m, labels, joint_rules, source=str(p)), rate, p, "markers")


def _flags(value: Any, what: str) -> np.ndarray:
    """A (T,) bool array from bools or 0/1 numbers (MATLAB logicals may load as uint8)."""
    a = np.asarray(value).ravel()
    if a.dtype == np.bool_:
        return a
    if a.dtype.kind not in "iuf" or not np.all((a == 0) | (a == 1)):
        shown = a[:8].tolist() if a.dtype.kind in "iufb" else a.dtype
        raise ValueError(f"{what} must hold booleans (or 0/1), got {shown}")
    return a == 1


def _interp_joints(joints: np.ndarray, rows: np.ndarray) -> np.ndarray:
    """Joints at fractional rows (T,), linear; NaN outside [0, len-1] or next to an invalid one."""
    n = len(joints)
    out = np.full((len(rows), *joints.shape[1:]), np.nan)
    ok = (rows >= 0) & (rows <= n - 1)
    r = rows[ok]
    lo = np.floor(r).astype(np.int64)
    hi = np.minimum(lo + 1, n - 1)
    w = (r - lo)[:, None, None]
    out[ok] = (1 - w) * joints[lo] + w * joints[hi]
    exact = ok.copy()
    exact[ok] = w[:, 0, 0] == 0  # an integer row does not depend on the next row
    out[exact] = joints[np.round(rows[exact]).astype(np.int64)]
    return out


# ----------------------------------------------------------------------------------- video
def _find_background(subject_dir: Path, cam: str) -> Path:
    patterns = [
        f"Background/*({cam}).avi",
        f"Image_Data/Background*({cam}).avi",
        f"**/*Background*({cam}).avi",
    ]
    for pat in patterns:
        hits = sorted(subject_dir.glob(pat))
        if hits:
            return hits[0]
    raise ValueError(
        f"{subject_dir}: no background video for camera {cam} (searched {patterns}); pass "
        f"background={{'{cam}': path}} or background_models"
    )


class HumanEvaSequence(Sequence):
    """A HumanEva-I trial as a :class:`Sequence` (built by :func:`load_humaneva`).

    Extra attributes: ``video_frames`` (V, T) int, the 0-based video frame of each camera per
    sequence frame; ``mocap_frames`` (T,) float, the 0-based (fractional) mocap row;
    ``background_models`` the per-camera :class:`BackgroundModel`. ``images(t)`` gives the
    (V, H, W, 3) uint8 BGR video frames.
    """

    def __init__(self, **kw: Any) -> None:
        self.__dict__.update(kw)
        self.cache_size = max(1, int(self.cache_size))
        self._image_cache: OrderedDict[int, np.ndarray] = OrderedDict()
        self._mask_cache: OrderedDict[int, np.ndarray] = OrderedDict()

    def _cached(self, cache: OrderedDict, t: int, load) -> np.ndarray:
        return lru_get(cache, t, load, self.cache_size)

    def images(self, t: int) -> np.ndarray:
        t = self._check_frame(t)
        return self._cached(
            self._image_cache,
            t,
            lambda k: np.stack(
                [v.read(int(self.video_frames[i, k])) for i, v in enumerate(self._videos)]
            ),
        )

    def _load_masks(self, t: int) -> np.ndarray:
        def load(k: int) -> np.ndarray:
            imgs = self.images(k)
            return np.stack(
                [bm.foreground(img) for bm, img in zip(self.background_models, imgs, strict=True)]
            )

        return self._cached(self._mask_cache, t, load)

    def close(self) -> None:
        for v in self._videos:
            v.close()

    def __getstate__(self) -> dict:
        state = super().__getstate__()
        state["_image_cache"] = OrderedDict()
        state["_mask_cache"] = OrderedDict()
        return state


def _rough_initial_pose(markers: np.ndarray, valid: np.ndarray) -> np.ndarray:
    """The model's rest pose at the first valid frame's pelvis, turned to face as its hips do."""
    from mocap_gym.body.mesh import load_body

    pose = load_body("model").rest_pose().copy()
    if not valid.any():
        return pose
    m = markers[int(np.argmax(valid))]
    pose[:3] = m[MARKERS.index("pelvis")]
    d = m[MARKERS.index("l_hip")] - m[MARKERS.index("r_hip")]  # +X in the rest pose
    pose[5] = math.atan2(d[1], d[0])  # Root rz
    return pose


def load_humaneva(
    root: str | os.PathLike[str],
    subject: str = "S1",
    action: str = "Walking",
    trial: int = 1,
    cameras: tuple[str, ...] = ("C1", "C2", "C3"),
    *,
    start_frame: int = 6,
    n_frames: int | None = None,
    mocap: str = "auto",
    joint_rules: Mapping[str, tuple[tuple[str, Any], ...]] | None = None,
    background: Mapping[str, str | os.PathLike[str]] | None = None,
    background_models: Mapping[str, BackgroundModel] | None = None,
    background_frames: int = 50,
    background_params: Mapping[str, Any] | None = None,
    initial_pose: np.ndarray | None = None,
    ofs_index_base: int = 1,
    cache_size: int = 8,
) -> HumanEvaSequence:
    """Load one HumanEva-I trial as a :class:`HumanEvaSequence` (see the module docstring).

    ==================== ========================== ================================================
    argument             default                    meaning
    ==================== ========================== ================================================
    ``root``             (required)                 folder holding ``S1`` ... ``S4``
    ``subject``          ``"S1"``                   subject folder
    ``action``/``trial`` ``"Walking"``, 1           trial files ``{Action}_{Trial}``
    ``cameras``          ``("C1", "C2", "C3")``     cameras, the first is the sync reference
    ``start_frame``      6                          first (0-based) reference video frame
    ``n_frames``         None                       at most this many frames (None: to the end)
    ``mocap``            ``"auto"``                 ``"c3d"``, ``"mat"`` or auto (.c3d if present)
    ``joint_rules``      :data:`JOINT_RULES`        marker -> joint rules for raw markers
    ``background``       searched                   ``{cam: video path}`` of empty-scene videos
    ``background_models`` None                      ``{cam: fitted BackgroundModel}`` (overrides)
    ``background_frames`` 50                        frames used to fit each background model
    ``background_params`` None                      keyword arguments of :class:`BackgroundModel`
    ``initial_pose``     rough (see below)          (51,) start pose of frame 0
    ``ofs_index_base``   1                          index origin of the ``.ofs`` numbers
    ``cache_size``       8                          frames kept decoded
    ==================== ========================== ================================================

    The default ``initial_pose`` is only rough: the tracking model's rest posture placed at the
    first valid frame's pelvis and turned like its hips (HumanEva has no pose ground truth);
    pass a fitted pose for the paper's protocol.
    """
    from mocap_gym.cameras import CameraRig, load_humaneva_cal

    sdir = Path(root) / subject
    if not sdir.is_dir():
        raise ValueError(f"{sdir}: missing subject folder (root should hold S1..S4)")
    if not cameras:
        raise ValueError("cameras must name at least one camera")
    unknown = [c for c in cameras if c not in CAMERAS]
    if unknown:
        raise ValueError(f"unknown HumanEva-I cameras {unknown}; expected some of {CAMERAS}")
    start_frame = integer(start_frame, "start_frame", minimum=0)
    if n_frames is not None:
        n_frames = integer(n_frames, "n_frames", minimum=1)
    if ofs_index_base not in (0, 1) or isinstance(ofs_index_base, bool):
        raise ValueError(f"ofs_index_base must be 0 or 1, got {ofs_index_base!r}")
    trial = integer(trial, "trial", minimum=0)
    stem = f"{action}_{trial}"
    # ---------------------------------------------------------------- mocap
    c3d_path = sdir / "Mocap_Data" / f"{stem}.c3d"
    mat_path = sdir / "Mocap_Data" / f"{stem}.mat"
    if mocap == "auto":
        mocap_path = c3d_path if c3d_path.is_file() else mat_path
    elif mocap in ("c3d", "mat"):
        mocap_path = c3d_path if mocap == "c3d" else mat_path
    else:
        raise ValueError(f"mocap must be 'auto', 'c3d' or 'mat', got {mocap!r}")
    if not mocap_path.is_file():
        raise ValueError(f"{mocap_path}: missing mocap file (looked for {stem}.c3d / .mat)")
    mc = read_mocap(mocap_path, joint_rules)
    # ---------------------------------------------------------------- videos, sync, cameras
    videos, ofs, cams = [], [], []
    for cam in cameras:
        v = VideoReader(sdir / "Image_Data" / f"{stem}_({cam}).avi")
        videos.append(v)
        ofs.append(read_ofs(sdir / "Sync_Data" / f"{stem}_({cam}).ofs"))
        cal = sdir / "Calibration_Data" / f"{cam}.cal"
        if not cal.is_file():
            raise ValueError(f"{cal}: missing calibration of camera {cam}")
        cams.append(load_humaneva_cal(cal, cam, v.width, v.height))
    rig = CameraRig(tuple(cams))
    base = int(ofs_index_base)
    ref = videos[0]
    f_ref = np.arange(int(start_frame), ref.count)
    im_st, mc_st, mc_sc = ofs[0]
    mocap_num = mc_st + (f_ref + base - im_st) * mc_sc  # in the .ofs numbering
    frames = [f_ref]
    ok = np.ones(len(f_ref), bool)
    for v, (im_c, mc_c, sc_c) in zip(videos[1:], ofs[1:], strict=True):
        f_c = np.round(im_c + (mocap_num - mc_c) / sc_c).astype(np.int64) - base
        ok &= (f_c >= 0) & (f_c < v.count)
        frames.append(f_c)
    if not ok.any():
        raise ValueError(
            f"{sdir}: no reference frame from {start_frame} on is covered by every camera "
            f"{list(cameras)} (check the .ofs files and videos)"
        )
    keep = np.flatnonzero(ok)
    keep = keep[keep == keep[0] + np.arange(len(keep))]  # the first contiguous run
    if n_frames is not None:
        keep = keep[: int(n_frames)]
    video_frames = np.stack([f[keep] for f in frames])
    mocap_rows = mocap_num[keep] - base
    markers = _interp_joints(mc.joints, mocap_rows)
    valid = np.all(np.isfinite(markers), axis=(1, 2))
    # ---------------------------------------------------------------- background models
    models = []
    for cam, v in zip(cameras, videos, strict=True):
        if background_models is not None and cam in background_models:
            models.append(background_models[cam])
            continue
        bpath = (
            Path(background[cam])
            if background and cam in background
            else _find_background(sdir, cam)
        )
        bvid = VideoReader(bpath)
        if (bvid.width, bvid.height) != (v.width, v.height):
            raise ValueError(
                f"{bpath}: background is {bvid.width}x{bvid.height}, camera {cam}'s video "
                f"{v.width}x{v.height}"
            )
        bvid.close()
        models.append(
            BackgroundModel(**dict(background_params or {})).fit(bvid.frames(background_frames))
        )
    if initial_pose is None:
        initial_pose = _rough_initial_pose(markers, valid)
    initial_pose = real_array(initial_pose, "initial_pose (radians, mm)", (51,))
    fps = mc.rate / ofs[0][2]
    return HumanEvaSequence(
        name=f"HumanEva-I/{subject}/{stem}",
        rig=rig,
        fps=fps,
        markers=markers,
        valid=valid,
        poses=None,
        initial_pose=initial_pose,
        subject=subject,
        metadata={
            "dataset": "HumanEva-I",
            "subject": subject,
            "action": action,
            "trial": int(trial),
            "cameras": list(cameras),
            "start_frame": int(video_frames[0, 0]),
            "mocap_file": str(mocap_path),
            "joints": mc.method,
        },
        video_frames=video_frames,
        mocap_frames=mocap_rows,
        background_models=models,
        _videos=videos,
        cache_size=cache_size,
    )
