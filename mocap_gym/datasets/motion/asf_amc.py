"""Acclaim ASF (skeleton) / AMC (motion) reader, as used by the CMU motion-capture database.

ASF: ``:units`` (``length`` scale, ``angle deg|rad``), ``:root`` (``order`` of the AMC root
values, ``axis`` order, rest ``position`` / ``orientation``), ``:bonedata`` (per bone
``direction``, ``length``, ``axis a b c XYZ``, ``dof``), ``:hierarchy``. AMC: a header
(``:FULLY-SPECIFIED``, ``:DEGREES`` / ``:RADIANS``) then, per frame, the frame number and one
line per bone with its ``dof`` values.

Kinematics (the Acclaim convention): bone ``b`` has the axis frame ``C_b`` = Rz(c)·Ry(b)·Rx(a)
(for ``axis a b c XYZ``; other orders likewise) and the motion rotation ``M_b`` = Rz·Ry·Rx of its
AMC ``rx ry rz`` values (missing DOF are 0). Its global rotation is
``G_b = G_parent · C_b·M_b·C_b⁻¹``; the bone ends at ``start + G_b · direction·length``.

Units: the ASF ``length`` value says how file lengths relate to inches: CMU's ``length 0.45``
means *multiply by 1/0.45 to get inches*; so ``unit_mm = 25.4 / length``.

The result is a :class:`~.clip.SourceClip` whose joints are the root and the bones (a joint sits
at its bone's start, which is the parent bone's end), renamed to the CMU BVH names
(:data:`ASF_TO_BVH`, e.g. ``lfemur`` → ``LeftUpLeg``) so the retargeter treats both formats alike.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from mocap_gym._values import real_number
from mocap_gym.datasets.motion.clip import CMU_TO_WORLD, SourceClip, axis_rotation

#: CMU ASF bone names → the names of the CMU "cgspeed" BVH conversion.
ASF_TO_BVH: dict[str, str] = {
    "root": "Hips",
    "lhipjoint": "LHipJoint",
    "lfemur": "LeftUpLeg",
    "ltibia": "LeftLeg",
    "lfoot": "LeftFoot",
    "ltoes": "LeftToeBase",
    "rhipjoint": "RHipJoint",
    "rfemur": "RightUpLeg",
    "rtibia": "RightLeg",
    "rfoot": "RightFoot",
    "rtoes": "RightToeBase",
    "lowerback": "LowerBack",
    "upperback": "Spine",
    "thorax": "Spine1",
    "lowerneck": "Neck",
    "upperneck": "Neck1",
    "head": "Head",
    "lclavicle": "LeftShoulder",
    "lhumerus": "LeftArm",
    "lradius": "LeftForeArm",
    "lwrist": "LeftHand",
    "lhand": "LeftFingerBase",
    "lfingers": "LeftHandIndex1",
    "lthumb": "LThumb",
    "rclavicle": "RightShoulder",
    "rhumerus": "RightArm",
    "rradius": "RightForeArm",
    "rwrist": "RightHand",
    "rhand": "RightFingerBase",
    "rfingers": "RightHandIndex1",
    "rthumb": "RThumb",
}


@dataclass(frozen=True)
class AsfBone:
    name: str
    direction: np.ndarray  # (3,) unit vector, rest, world (file) axes
    length: float  # file units
    axis: np.ndarray  # (3, 3) C_b
    dof: tuple[str, ...]  # e.g. ("rx", "ry", "rz"); may include "tx", "ty", "tz", "l"


@dataclass(frozen=True)
class AsfSkeleton:
    """A parsed ASF file. ``bones[0]`` is the root (direction 0, length 0)."""

    bones: tuple[AsfBone, ...]
    parents: np.ndarray
    root_order: tuple[str, ...]
    root_position: np.ndarray
    root_axis: np.ndarray
    length_unit: float
    degrees: bool
    path: str = ""
    index: dict[str, int] = field(default_factory=dict, repr=False)

    @property
    def unit_mm(self) -> float:
        return 25.4 / self.length_unit


def _err(path: str, line: int, msg: str) -> ValueError:
    return ValueError(f"{path}:{line}: {msg}")


def _nums(path: str, line: int, toks: list[str], n: int, what: str, extra: int = 0) -> np.ndarray:
    """``n`` finite numbers from ``toks`` (which may hold up to ``extra`` tokens more)."""
    if not n <= len(toks) <= n + extra:
        want = f"{n}" if not extra else f"{n} (+ up to {extra} more tokens)"
        raise _err(path, line, f"{what}: expected {want} numbers, got {len(toks)}: {toks}")
    try:
        values = np.array([float(x) for x in toks[:n]])
    except ValueError:
        raise _err(path, line, f"{what}: non-numeric value in {' '.join(toks)!r}") from None
    if not np.all(np.isfinite(values)):
        raise _err(path, line, f"{what}: expected finite numbers, got {' '.join(toks[:n])!r}")
    return values


def _word(path: str, line: int, toks: list[str], what: str) -> str:
    """The single value of a ``key value`` line."""
    if len(toks) != 2:
        raise _err(path, line, f"{what}: expected one value, got {len(toks) - 1}: {toks[1:]}")
    return toks[1]


def _axis_order(path: str, line: int, order: str, what: str) -> str:
    """An Euler axis order: a permutation of ``XYZ``."""
    if sorted(order.upper()) != ["X", "Y", "Z"]:
        raise _err(path, line, f"{what}: axis order must be a permutation of XYZ, got {order!r}")
    return order.upper()


def _unique_tokens(
    path: str, line: int, toks: list[str], allowed: tuple[str, ...], what: str
) -> tuple[str, ...]:
    """``toks`` when each is one of ``allowed`` and none repeats."""
    bad = [t for t in toks if t not in allowed]
    if bad:
        raise _err(path, line, f"{what}: unknown {bad}; expected some of {list(allowed)}")
    repeated = sorted({t for t in toks if toks.count(t) > 1})
    if repeated:
        raise _err(path, line, f"{what}: {repeated} listed more than once")
    return tuple(toks)


_ROOT_ORDER = ("TX", "TY", "TZ", "RX", "RY", "RZ")
_DOFS = ("rx", "ry", "rz", "tx", "ty", "tz", "l")
#: The ``:bonedata`` fields this reader uses (others, e.g. ``id`` and ``limits``, are skipped).
_BONE_FIELDS = ("name", "direction", "length", "axis", "dof")


def _euler(order: str, angles_rad: np.ndarray) -> np.ndarray:
    """Rotation applying the axes in ``order`` one after the other ("XYZ" → Rz·Ry·Rx)."""
    r = np.eye(3)
    for ax, a in zip(order.lower(), angles_rad, strict=True):
        r = axis_rotation(ax, a) @ r
    return r


def _bone_field(path: str, ln: int, toks: list[str], key: str, cur: dict, degrees: bool) -> None:
    """Store one ``key value...`` line of a ``:bonedata`` entry into ``cur``."""
    if key in _BONE_FIELDS:
        if key in cur["seen"]:
            raise _err(path, ln, f"bone field {key!r} given twice")
        cur["seen"].add(key)
    if key == "name":
        name = _word(path, ln, toks, "name")
        if name == "root":
            raise _err(path, ln, "a bone must not be named 'root' (the root is implicit)")
        cur["name"] = name
    elif key == "direction":
        d = _nums(path, ln, toks[1:], 3, "direction")
        n = np.linalg.norm(d)
        if not n > 0:
            raise _err(path, ln, f"direction must be a non-zero vector, got {d.tolist()}")
        cur["direction"] = d / n
    elif key == "length":
        length = float(_nums(path, ln, toks[1:], 1, "length")[0])
        if length < 0:
            raise _err(path, ln, f"length must be >= 0, got {length}")
        cur["length"] = length
    elif key == "axis":
        a = _nums(path, ln, toks[1:], 3, "axis", extra=1)
        order = _axis_order(path, ln, toks[4], "axis") if len(toks) > 4 else "XYZ"
        cur["axis"] = _euler(order, np.deg2rad(a) if degrees else a)
    elif key == "dof":
        if len(toks) < 2:
            raise _err(path, ln, "dof: expected degrees of freedom, got none")
        lower = [t.lower() for t in toks[1:]]
        cur["dof"] = _unique_tokens(path, ln, lower, _DOFS, "dof")


def parse_asf(text: str, path: str = "<string>") -> AsfSkeleton:
    """Parse ASF text (``path`` only for messages)."""
    lines = text.splitlines()
    length_unit, degrees = 1.0, True
    root_order: tuple[str, ...] = ("TX", "TY", "TZ", "RX", "RY", "RZ")
    root_axis_order, root_pos, root_ori = "XYZ", np.zeros(3), np.zeros(3)
    bones: list[dict] = []
    hierarchy: list[tuple[int, list[str]]] = []
    section = ""
    cur: dict | None = None
    for ln, raw in enumerate(lines, start=1):
        s = raw.split("#")[0].strip()
        if not s:
            continue
        toks = s.split()
        if toks[0].startswith(":"):
            section = toks[0][1:].lower()
            continue
        key = toks[0].lower()
        if section == "units":
            if key == "length":
                length_unit = float(_nums(path, ln, toks[1:], 1, "length")[0])
                if not length_unit > 0:
                    raise _err(path, ln, f"length unit must be positive, got {length_unit}")
            elif key == "angle":
                unit = _word(path, ln, toks, "angle").lower()
                if unit not in ("deg", "rad"):
                    raise _err(path, ln, f"angle unit must be deg or rad, got {toks[1]!r}")
                degrees = unit == "deg"
        elif section == "root":
            if key == "order":
                if len(toks) < 2:
                    raise _err(path, ln, "root order: expected channel names, got none")
                upper = [t.upper() for t in toks[1:]]
                root_order = _unique_tokens(path, ln, upper, _ROOT_ORDER, "root order")
            elif key == "axis":
                root_axis_order = _axis_order(
                    path, ln, _word(path, ln, toks, "root axis"), "root axis"
                )
            elif key == "position":
                root_pos = _nums(path, ln, toks[1:], 3, "root position")
            elif key == "orientation":
                root_ori = _nums(path, ln, toks[1:], 3, "root orientation")
        elif section == "bonedata":
            if key == "begin":
                if cur is not None:
                    raise _err(
                        path,
                        ln,
                        f"'begin' inside the bone opened on line {cur['line']} (missing 'end')",
                    )
                cur = {"line": ln, "dof": (), "axis": np.eye(3), "seen": set()}
            elif key == "end":
                if cur is None or "name" not in cur:
                    raise _err(path, ln, "bone 'end' without 'begin' and 'name'")
                for need in ("direction", "length"):
                    if need not in cur:
                        raise _err(path, cur["line"], f"bone {cur['name']!r} has no {need}")
                if any(b["name"] == cur["name"] for b in bones):
                    raise _err(path, cur["line"], f"bone {cur['name']!r} is defined twice")
                bones.append(cur)
                cur = None
            elif cur is None:
                raise _err(path, ln, f"{toks[0]!r} outside a bone's begin ... end")
            else:
                _bone_field(path, ln, toks, key, cur, degrees)
        elif section == "hierarchy":
            if key in ("begin", "end"):
                continue
            hierarchy.append((ln, toks))
    if cur is not None:
        raise _err(path, cur["line"], "bone without 'end' (truncated ASF?)")
    if not bones and not hierarchy:
        raise ValueError(f"{path}: no :bonedata / :hierarchy (not an ASF file?)")
    ang = np.deg2rad(root_ori) if degrees else root_ori
    root = AsfBone("root", np.zeros(3), 0.0, _euler(root_axis_order, ang), ())
    by_name = {b["name"]: b for b in bones}
    parent_of: dict[str, str] = {}
    for ln, toks in hierarchy:
        if toks[0] != "root" and toks[0] not in by_name:
            raise _err(path, ln, f"hierarchy names unknown bone {toks[0]!r}")
        for child in toks[1:]:
            if child not in by_name:
                raise _err(path, ln, f"hierarchy names unknown bone {child!r}")
            if child in parent_of:
                raise _err(path, ln, f"bone {child!r} already has the parent {parent_of[child]!r}")
            parent_of[child] = toks[0]
    # order parents first (breadth-first from the root)
    ordered = ["root"]
    k = 0
    while k < len(ordered):
        ordered += [c for c in by_name if parent_of.get(c) == ordered[k]]
        k += 1
    missing = sorted(set(by_name) - set(ordered))
    if missing:
        raise ValueError(f"{path}: bones not connected to the root in :hierarchy: {missing}")
    index = {n: i for i, n in enumerate(ordered)}
    out_bones = [root] + [
        AsfBone(
            n, by_name[n]["direction"], by_name[n]["length"], by_name[n]["axis"], by_name[n]["dof"]
        )
        for n in ordered[1:]
    ]
    parents = np.array([-1] + [index[parent_of[n]] for n in ordered[1:]], dtype=np.int64)
    return AsfSkeleton(
        bones=tuple(out_bones),
        parents=parents,
        root_order=root_order,
        root_position=root_pos,
        root_axis=root.axis,
        length_unit=length_unit,
        degrees=degrees,
        path=path,
        index=index,
    )


def _read_text(p: Path) -> str:
    try:
        return p.read_text(encoding="utf-8", errors="strict")
    except UnicodeDecodeError as exc:
        raise ValueError(f"{p}: not a UTF-8/ASCII text file ({exc})") from None


def read_asf(path: str | os.PathLike) -> AsfSkeleton:
    """Read an ASF file; ``ValueError`` naming the file and line on malformed input."""
    p = Path(path)
    return parse_asf(_read_text(p), str(p))


def parse_amc(text: str, asf: AsfSkeleton, path: str = "<string>") -> dict[str, np.ndarray]:
    """Parse AMC text: bone name → (T, n_dof) values as written (degrees or radians per header).

    Frames must be numbered 1, 2, … consecutively, and every frame must give each bone with DOF
    exactly once, with exactly its DOF count of finite numbers (the root: its ``order``), and
    the last line must end with its line break (a file cut inside its last number otherwise
    reads as whole); otherwise ``ValueError`` naming the file and line.
    """
    degrees = asf.degrees
    frames: list[dict[str, np.ndarray]] = []
    frame_lines: list[int] = []  # per frame, its last line (for messages)
    expect = {b.name: len([d for d in b.dof if d != "l"]) for b in asf.bones[1:]}
    expect["root"] = len(asf.root_order)
    for ln, raw in enumerate(text.splitlines(), start=1):
        s = raw.split("#")[0].strip()
        if not s:
            continue
        if s.startswith(":"):
            if s.upper() == ":DEGREES":
                degrees = True
            elif s.upper() == ":RADIANS":
                degrees = False
            continue
        toks = s.split()
        if len(toks) == 1 and toks[0].isdigit():
            n = int(toks[0])
            if n != len(frames) + 1:
                raise _err(
                    path, ln, f"frame number {n} out of sequence (expected {len(frames) + 1})"
                )
            frames.append({})
            frame_lines.append(ln)
            continue
        if not frames:
            raise _err(path, ln, f"bone values before the first frame number: {s!r}")
        name = toks[0]
        if name not in expect:
            raise _err(path, ln, f"bone {name!r} is not in the ASF {asf.path}")
        if len(toks) - 1 != expect[name]:
            raise _err(
                path, ln, f"bone {name!r} has {len(toks) - 1} values, expected {expect[name]}"
            )
        if name in frames[-1]:
            raise _err(path, ln, f"bone {name!r} appears twice in frame {len(frames)}")
        frames[-1][name] = _nums(path, ln, toks[1:], expect[name], name)
        frame_lines[-1] = ln
    if not frames:
        raise ValueError(f"{path}: no frames in the AMC file")
    if not frames[-1]:
        raise ValueError(f"{path}: the last frame ({len(frames)}) is empty (truncated AMC?)")
    needed = [n for n, k in expect.items() if k > 0]
    for k, f in enumerate(frames):
        missing = [n for n in needed if n not in f]
        if missing:
            raise _err(
                path, frame_lines[k], f"frame {k + 1} lacks bone(s) {missing} (every bone with "
                "degrees of freedom must appear in every frame)",
            )  # fmt: skip
    last = text.splitlines()[-1] if text.strip() else ""
    if not text.endswith(("\n", "\r")) and last.split("#")[0].strip():
        # a file cut inside its last number still has the right count of values
        raise _err(
            path, len(text.splitlines()), "the last line ends without a line break (truncated "
            "AMC?); a whole file ends each line with one",
        )  # fmt: skip
    out: dict[str, np.ndarray] = {}
    for name, n in expect.items():
        arr = np.zeros((len(frames), n))
        for k, f in enumerate(frames):
            if name in f:
                arr[k] = f[name]
        out[name] = arr
    out[":degrees"] = np.array(degrees)
    return out


def read_asf_amc(
    asf_path: str | os.PathLike, amc_path: str | os.PathLike, fps: float = 120.0
) -> SourceClip:
    """Read an ASF/AMC pair into a :class:`SourceClip` (file units, CMU axes, BVH joint names).

    ``fps``: AMC files do not store the frame rate; CMU's are 120 fps.
    """
    fps = real_number(fps, "read_asf_amc: fps (Hz)", positive=True)
    asf = read_asf(asf_path)
    amc_p = Path(amc_path)
    vals = parse_amc(_read_text(amc_p), asf, str(amc_p))
    return clip_from_asf_amc(asf, vals, fps, source=str(amc_p))


def clip_from_asf_amc(
    asf: AsfSkeleton, vals: dict[str, np.ndarray], fps: float, source: str = ""
) -> SourceClip:
    degrees = bool(vals[":degrees"])
    conv = np.deg2rad if degrees else (lambda a: np.asarray(a, dtype=np.float64))
    nb = len(asf.bones)
    t = vals["root"].shape[0]
    local = np.broadcast_to(np.eye(3), (t, nb, 3, 3)).copy()
    offsets = np.zeros((nb, 3))
    end_sites = np.full((nb, 3), np.nan)
    has_child = np.zeros(nb, dtype=bool)
    has_child[asf.parents[asf.parents >= 0]] = True
    # root: translation and rotation from the order line
    rv = vals["root"]
    root_pos = np.broadcast_to(asf.root_position, (t, 3)).copy()
    rot_vals = np.zeros((t, 3))
    rot_order = ""
    for k, ch in enumerate(asf.root_order):
        if ch in ("TX", "TY", "TZ"):
            root_pos[:, "XYZ".index(ch[1])] = rv[:, k]
        elif ch in ("RX", "RY", "RZ"):
            rot_vals[:, len(rot_order)] = rv[:, k]
            rot_order += ch[1]
    m = np.broadcast_to(np.eye(3), (t, 3, 3))
    for k, ax in enumerate(rot_order):
        m = axis_rotation(ax, conv(rot_vals[:, k])) @ m
    c = asf.root_axis
    local[:, 0] = c @ m @ c.T
    for i in range(1, nb):
        b = asf.bones[i]
        p = asf.parents[i]
        if p > 0:
            pb = asf.bones[p]
            offsets[i] = pb.direction * pb.length
        else:
            offsets[i] = 0.0  # root children start at the root position
        if not has_child[i]:
            end_sites[i] = b.direction * b.length
        v = vals.get(b.name)
        rdofs = [d for d in b.dof if d in ("rx", "ry", "rz")]
        if v is None or not rdofs:
            continue
        ang = {d: conv(v[:, k]) for k, d in enumerate(d for d in b.dof if d != "l") if d in rdofs}
        mb = np.broadcast_to(np.eye(3), (t, 3, 3))
        for ax in "xyz":  # M = Rz·Ry·Rx
            if "r" + ax in ang:
                mb = axis_rotation(ax, ang["r" + ax]) @ mb
        local[:, i] = b.axis @ mb @ b.axis.T
    names = tuple(ASF_TO_BVH.get(b.name, b.name) for b in asf.bones)
    return SourceClip(
        names=names,
        parents=asf.parents.copy(),
        offsets=offsets,
        end_sites=end_sites,
        local_rotations=local,
        root_positions=root_pos,
        fps=float(fps),
        unit_mm=asf.unit_mm,
        to_world=CMU_TO_WORLD.copy(),
        source=source,
    )
