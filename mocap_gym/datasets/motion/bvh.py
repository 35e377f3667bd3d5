"""BVH (Biovision hierarchy) reader and writer.

Reader: :func:`read_bvh` parses the ``HIERARCHY`` (joints, offsets, per-joint channel lists, end
sites) and the ``MOTION`` block (frame count, frame time, one line of numbers per frame) into a
:class:`BvhFile` (raw channels: angles in degrees, positions in file units), and
:meth:`BvhFile.to_clip` turns that into a :class:`~.clip.SourceClip` (local rotation matrices,
root positions). Any channel order per joint is honoured: the local rotation is the product of
the rotation channels *in the order listed* (``Zrotation Yrotation Xrotation`` → Rz·Ry·Rx), and
position channels add to the joint's offset.

Malformed input (no ``MOTION``, a frame line with the wrong number of values, a non-numeric or
non-finite value (``nan``, ``inf``) in an offset or a frame, a repeated joint name or channel,
fewer or more frame lines than ``Frames:`` says, a last frame line without its line break (the
mark of a file cut inside its last number), unbalanced braces) raises ``ValueError`` naming the
file and the 1-based line number.

Writer: :func:`write_bvh` exports full poses of our 16-joint skeleton as a standard BVH (Z up,
millimetres): offsets from the skeleton's rest pose, ``ZYX`` rotation channels holding each joint's
world-aligned local rotation ``C_j·Rzyx·C_jᵀ`` (so any BVH viewer shows the right motion, elbows
and wrists included); :func:`poses_from_skeleton_bvh` reads such a file back into full poses.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from mocap_gym._values import real_number
from mocap_gym.body.skeleton import (
    JOINTS,
    N_JOINTS,
    PARENTS,
    Skeleton,
    check_full_poses,
    matrix_to_euler_zyx,
)
from mocap_gym.datasets.motion.clip import CMU_TO_WORLD, SourceClip, axis_rotation

_ROT_CHANNELS = ("Xrotation", "Yrotation", "Zrotation")
_POS_CHANNELS = ("Xposition", "Yposition", "Zposition")

#: Millimetres per unit of the CMU "cgspeed" BVH files: their lengths are the ASF's (``:units
#: length 0.45``: one unit is 1/0.45 inch).
CMU_BVH_UNIT_MM = 25.4 / 0.45


@dataclass(frozen=True)
class BvhFile:
    """A parsed BVH file, values as written.

    Attributes: ``names`` (J,), ``parents`` (J,) int (-1 for the root), ``offsets`` (J, 3) file
    units, ``channels`` per joint (tuple of channel names), ``end_sites`` (J, 3) file units (NaN
    where a joint has none), ``frame_time`` seconds, ``frames`` (T, C) float64 (degrees for
    rotation channels, file units for positions), ``path``.
    """

    names: tuple[str, ...]
    parents: np.ndarray
    offsets: np.ndarray
    channels: tuple[tuple[str, ...], ...]
    end_sites: np.ndarray
    frame_time: float
    frames: np.ndarray = field(repr=False)
    path: str = ""

    @property
    def n_frames(self) -> int:
        return int(self.frames.shape[0])

    @property
    def fps(self) -> float:
        return 1.0 / self.frame_time

    def channel_slices(self) -> list[slice]:
        """Per joint, its columns in :attr:`frames`."""
        out, start = [], 0
        for ch in self.channels:
            out.append(slice(start, start + len(ch)))
            start += len(ch)
        return out

    def to_clip(
        self, unit_mm: float | None = None, to_world: np.ndarray | None = None
    ) -> SourceClip:
        """Local rotation matrices and root positions. Defaults suit the CMU BVH files (Y up;
        :data:`CMU_BVH_UNIT_MM`)."""
        t, nj = self.n_frames, len(self.names)
        local = np.broadcast_to(np.eye(3), (t, nj, 3, 3)).copy()
        root = np.broadcast_to(self.offsets[0], (t, 3)).copy()
        for j, (ch, sl) in enumerate(zip(self.channels, self.channel_slices(), strict=True)):
            vals = self.frames[:, sl]
            rot = np.broadcast_to(np.eye(3), (t, 3, 3))
            for k, name in enumerate(ch):
                if name in _ROT_CHANNELS:
                    rot = rot @ axis_rotation(name[0], np.deg2rad(vals[:, k]))
                elif j == 0:
                    root[:, _POS_CHANNELS.index(name)] += vals[:, k]
                # position channels on non-root joints are rare; they are ignored (documented)
            local[:, j] = rot
        return SourceClip(
            names=self.names,
            parents=self.parents,
            offsets=self.offsets,
            end_sites=self.end_sites,
            local_rotations=local,
            root_positions=root,
            fps=self.fps,
            unit_mm=CMU_BVH_UNIT_MM if unit_mm is None else float(unit_mm),
            to_world=CMU_TO_WORLD.copy() if to_world is None else np.asarray(to_world, float),
            source=self.path,
        )


class _Lines:
    """Token stream over a file's lines with 1-based line numbers, for error messages."""

    def __init__(self, path: str, text: str) -> None:
        self.path = path
        self.lines = text.splitlines()
        self.i = 0  # index of the next line

    def error(self, msg: str, line: int | None = None) -> ValueError:
        ln = self.i if line is None else line
        return ValueError(f"{self.path}:{ln}: {msg}")

    def next_tokens(self, what: str) -> list[str]:
        while self.i < len(self.lines):
            toks = self.lines[self.i].split()
            self.i += 1
            if toks:
                return toks
        raise self.error(f"unexpected end of file while reading {what} (truncated BVH?)")


def _floats(lines: _Lines, toks: list[str], n: int, what: str) -> np.ndarray:
    if len(toks) != n:
        raise lines.error(f"{what}: expected {n} numbers, got {len(toks)}: {' '.join(toks)!r}")
    try:
        values = np.array([float(x) for x in toks])
    except ValueError:
        raise lines.error(f"{what}: non-numeric value in {' '.join(toks)!r}") from None
    if not np.all(np.isfinite(values)):
        raise lines.error(f"{what}: expected {n} finite numbers, got {' '.join(toks)!r}")
    return values


def parse_bvh(text: str, path: str = "<string>") -> BvhFile:
    """Parse BVH text; ``path`` is only used in error messages. See :func:`read_bvh`."""
    lines = _Lines(path, text)
    toks = lines.next_tokens("HIERARCHY")
    if toks[0].upper() != "HIERARCHY":
        raise lines.error(f"expected 'HIERARCHY', got {toks[0]!r} (not a BVH file?)")
    names: list[str] = []
    parents: list[int] = []
    offsets: list[np.ndarray] = []
    channels: list[tuple[str, ...]] = []
    ends: dict[int, np.ndarray] = {}
    stack: list[int] = []  # open joints; -2 marks an open End Site
    toks = lines.next_tokens("ROOT")
    while True:
        key = toks[0].upper()
        if key in ("ROOT", "JOINT"):
            if key == "ROOT" and names:
                raise lines.error("a second ROOT is not supported")
            if key == "JOINT" and not stack:
                raise lines.error("JOINT outside of any ROOT")
            if stack and stack[-1] == -2:
                raise lines.error("JOINT inside an End Site")
            if len(toks) < 2:
                raise lines.error(f"{toks[0]} without a name")
            joint_name = " ".join(toks[1:])
            if joint_name in names:
                raise lines.error(f"joint name {joint_name!r} appears twice (names must be unique)")
            names.append(joint_name)
            parents.append(stack[-1] if stack else -1)
            if lines.next_tokens("'{'") != ["{"]:
                raise lines.error("expected '{'")
            stack.append(len(names) - 1)
            toks = lines.next_tokens("OFFSET")
            if toks[0].upper() != "OFFSET":
                raise lines.error(f"expected OFFSET, got {toks[0]!r}")
            offsets.append(_floats(lines, toks[1:], 3, "OFFSET"))
            toks = lines.next_tokens("CHANNELS")
            if toks[0].upper() != "CHANNELS":
                raise lines.error(f"expected CHANNELS, got {toks[0]!r}")
            try:
                n = int(toks[1])
            except (IndexError, ValueError):
                raise lines.error("CHANNELS must be followed by a count") from None
            ch = tuple(toks[2:])
            if len(ch) != n:
                raise lines.error(f"CHANNELS says {n} channels but lists {len(ch)}")
            bad = [c for c in ch if c not in _ROT_CHANNELS + _POS_CHANNELS]
            if bad:
                raise lines.error(
                    f"unknown channel names {bad}; expected {list(_POS_CHANNELS + _ROT_CHANNELS)}"
                )
            repeated = sorted({c for c in ch if ch.count(c) > 1})
            if repeated:
                raise lines.error(f"CHANNELS lists {repeated} more than once")
            channels.append(ch)
        elif key == "END":
            if not stack or stack[-1] < 0:
                raise lines.error("End Site outside of a joint")
            if lines.next_tokens("'{'") != ["{"]:
                raise lines.error("expected '{'")
            toks = lines.next_tokens("OFFSET")
            if toks[0].upper() != "OFFSET":
                raise lines.error(f"expected OFFSET, got {toks[0]!r}")
            ends[stack[-1]] = _floats(lines, toks[1:], 3, "End Site OFFSET")
            stack.append(-2)
        elif key == "}":
            if not stack:
                raise lines.error("unbalanced '}'")
            stack.pop()
        elif key == "MOTION":
            if stack:
                raise lines.error("MOTION before the hierarchy is closed (missing '}')")
            break
        else:
            raise lines.error(f"unexpected {toks[0]!r} in the hierarchy")
        try:
            toks = lines.next_tokens("MOTION")
        except ValueError:
            raise lines.error("no MOTION section (truncated BVH?)") from None
    if not names:
        raise lines.error("no joints in the hierarchy")

    toks = lines.next_tokens("Frames:")
    if toks[0].lower() != "frames:" or len(toks) != 2:
        raise lines.error(f"expected 'Frames: N', got {' '.join(toks)!r}")
    try:
        n_frames = int(toks[1])
    except ValueError:
        raise lines.error(f"frame count {toks[1]!r} is not an integer") from None
    if n_frames < 0:
        raise lines.error(f"negative frame count {n_frames}")
    toks = lines.next_tokens("Frame Time:")
    if [t.lower() for t in toks[:2]] != ["frame", "time:"] or len(toks) != 3:
        raise lines.error(f"expected 'Frame Time: seconds', got {' '.join(toks)!r}")
    try:
        frame_time = float(toks[2])
    except ValueError:
        raise lines.error(f"frame time {toks[2]!r} is not a number") from None
    if not (np.isfinite(frame_time) and frame_time > 0):
        raise lines.error(f"frame time must be positive, got {frame_time}")

    n_ch = sum(len(c) for c in channels)
    first = lines.i
    rows = [r for r in lines.lines[first:]]
    # drop trailing blank lines only; a blank line between frames is an error below
    while rows and not rows[-1].strip():
        rows.pop()
    if len(rows) != n_frames:
        raise ValueError(
            f"{path}:{first + min(len(rows), n_frames) + (len(rows) < n_frames)}: header says "
            f"Frames: {n_frames} but the file has {len(rows)} frame lines"
            + (" (truncated BVH?)" if len(rows) < n_frames else "")
        )
    frames = np.empty((n_frames, n_ch))
    for k, row in enumerate(rows):
        toks = row.split()
        if len(toks) != n_ch:
            raise ValueError(
                f"{path}:{first + k + 1}: frame {k} has {len(toks)} values, expected {n_ch} "
                f"(the hierarchy declares {n_ch} channels)"
            )
        try:
            frames[k] = [float(x) for x in toks]
        except ValueError:
            bad = next(x for x in toks if not _is_float(x))
            raise ValueError(f"{path}:{first + k + 1}: non-numeric value {bad!r}") from None
    if not np.all(np.isfinite(frames)):
        k = int(np.argwhere(~np.isfinite(frames))[0, 0])
        raise ValueError(f"{path}:{first + k + 1}: non-finite value in frame {k}")
    if rows and not text.endswith(("\n", "\r")) and lines.lines[-1] == rows[-1]:
        # a file cut inside its last number still has the right count of values
        raise ValueError(
            f"{path}:{first + len(rows)}: the last frame line ends without a line break "
            "(truncated BVH?); a whole file ends each frame line with one"
        )
    end_sites = np.full((len(names), 3), np.nan)
    for j, off in ends.items():
        end_sites[j] = off
    return BvhFile(
        names=tuple(names),
        parents=np.array(parents, dtype=np.int64),
        offsets=np.array(offsets),
        channels=tuple(channels),
        end_sites=end_sites,
        frame_time=frame_time,
        frames=frames,
        path=path,
    )


def _is_float(x: str) -> bool:
    try:
        float(x)
    except ValueError:
        return False
    return True


def read_bvh(path: str | os.PathLike) -> BvhFile:
    """Read a BVH file. Raises ``ValueError`` naming the file and line on malformed input."""
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8", errors="strict")
    except UnicodeDecodeError as e:
        raise ValueError(f"{p}: not a text BVH file ({e})") from None
    return parse_bvh(text, str(p))


# --------------------------------------------------------------------------- writer

#: End-site offsets (mm) of our leaf joints in the exported BVH (head top, hand, toe).
_END_SITES = {
    "Neck": np.array([0.0, 0.0, 250.0]),
    "LWrist": np.array([80.0, 0.0, -60.0]),
    "RWrist": np.array([-80.0, 0.0, -60.0]),
    "LAnkle": np.array([0.0, -140.0, -60.0]),
    "RAnkle": np.array([0.0, -140.0, -60.0]),
}


def _fmt(v: np.ndarray) -> str:
    return " ".join(f"{x:.6f}" for x in v)


def write_bvh(
    path: str | os.PathLike, full_poses: np.ndarray, skeleton: Skeleton, fps: float
) -> Path:
    """Write full poses (T, 51) mm/rad of ``skeleton`` as a BVH file (Z up, millimetres).

    Channels: the Root has ``Xposition Yposition Zposition Zrotation Yrotation Xrotation``, the
    others ``Zrotation Yrotation Xrotation``, in degrees; each joint's rotation is its
    world-aligned local rotation ``C_j·Rz·Ry·Rx·C_jᵀ`` decomposed as Z·Y·X, so the file is a
    standard BVH. Read it back with :func:`poses_from_skeleton_bvh`.
    """
    poses = check_full_poses(full_poses)
    fps = real_number(fps, "write_bvh: fps (Hz)", positive=True)
    t = poses.shape[0]
    local = skeleton.local_rotations(poses[:, 3:].reshape(t, N_JOINTS, 3))
    ang = np.rad2deg(matrix_to_euler_zyx(local))  # (T, 16, 3) rx ry rz
    offsets = skeleton.offsets
    children = {j: [c for c in range(N_JOINTS) if PARENTS[c] == j] for j in range(N_JOINTS)}
    out: list[str] = ["HIERARCHY"]

    def emit(j: int, depth: int) -> None:
        ind = "\t" * depth
        out.append(f"{ind}{'ROOT' if j == 0 else 'JOINT'} {JOINTS[j]}")
        out.append(f"{ind}{{")
        off = np.zeros(3) if j == 0 else offsets[j]
        out.append(f"{ind}\tOFFSET {_fmt(off)}")
        if j == 0:
            out.append(
                f"{ind}\tCHANNELS 6 Xposition Yposition Zposition Zrotation Yrotation Xrotation"
            )
        else:
            out.append(f"{ind}\tCHANNELS 3 Zrotation Yrotation Xrotation")
        for c in children[j]:
            emit(c, depth + 1)
        if not children[j]:
            out.append(f"{ind}\tEnd Site")
            out.append(f"{ind}\t{{")
            out.append(f"{ind}\t\tOFFSET {_fmt(_END_SITES.get(JOINTS[j], np.zeros(3)))}")
            out.append(f"{ind}\t}}")
        out.append(f"{ind}}}")

    emit(0, 0)
    out.append("MOTION")
    out.append(f"Frames: {t}")
    out.append(f"Frame Time: {1.0 / fps:.10f}")
    zyx = ang[..., ::-1].reshape(t, -1)  # per joint rz ry rx
    for k in range(t):
        out.append(_fmt(poses[k, :3]) + " " + _fmt(zyx[k]))
    p = Path(path)
    p.write_text("\n".join(out) + "\n", encoding="utf-8")
    return p


def is_skeleton_bvh(bvh: BvhFile) -> bool:
    """True when ``bvh`` has exactly our 16 joints in our tree (e.g. written by :func:`write_bvh`)."""
    return bvh.names == JOINTS and np.array_equal(bvh.parents, PARENTS)


def poses_from_skeleton_bvh(bvh: BvhFile, skeleton: Skeleton) -> np.ndarray:
    """Full poses (T, 51) mm/rad from a BVH of our 16-joint skeleton (any channel orders).

    The BVH's root position is taken as is (mm); each joint's local rotation ``L`` becomes the
    angles of ``C_jᵀ·L·C_j``.
    """
    if not is_skeleton_bvh(bvh):
        raise ValueError(
            f"{bvh.path}: not a BVH of our 16-joint skeleton (joints {list(bvh.names)}); "
            "retarget it with mocap_gym.datasets.motion.retarget instead"
        )
    clip = bvh.to_clip(unit_mm=1.0, to_world=np.eye(3))
    c = skeleton.frames
    m = np.einsum("jba,tjbc,jcd->tjad", c, clip.local_rotations, c)
    ang = matrix_to_euler_zyx(m)
    out = np.empty((clip.n_frames, 3 + 3 * N_JOINTS))
    out[:, :3] = clip.root_positions
    out[:, 3:] = ang.reshape(clip.n_frames, -1)
    return out


__all__ = [
    "CMU_BVH_UNIT_MM",
    "BvhFile",
    "is_skeleton_bvh",
    "parse_bvh",
    "poses_from_skeleton_bvh",
    "read_bvh",
    "write_bvh",
]
