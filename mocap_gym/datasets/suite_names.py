"""Names of the suite sequences: ``SUITE[@NOISE]/SUBJECT_ACTION``, families, variants, versions.

See :mod:`mocap_gym.datasets.suites` for what each family and variant holds; this module parses
and lists the names (:func:`parse_name`, :func:`suite_names`, :func:`sequence_names`), raising a
``ValueError`` that lists the valid families, variants, noise levels, subjects and actions.
"""

from __future__ import annotations

import difflib
import re
import zlib
from collections.abc import Mapping
from dataclasses import dataclass, field

from mocap_gym.datasets.synthetic.noise import MaskNoise, get_noise, noise_names

__all__ = [
    "ACTIONS",
    "ALIASES",
    "CMU_CLIPS",
    "FAMILIES",
    "SUBJECT_NAMES",
    "V3_CMU_CLIPS",
    "VARIANTS",
    "Family",
    "SequenceName",
    "Variant",
    "parse_name",
    "sequence_names",
    "split_name",
    "suite_names",
]

SUBJECT_NAMES: tuple[str, ...] = ("S1", "S2", "S3")
ACTIONS: tuple[str, ...] = ("walking", "gesturing", "boxing")
#: The CMU clip of each action up to version 3 (files of ``../shared/motions``; see its README):
#: gesturing is 111_37, a wave of one raised hand.
V3_CMU_CLIPS: dict[str, str] = {
    "walking": "07_01.bvh",
    "gesturing": "111_37.bvh",
    "boxing": "80_10.bvh",
}
#: The CMU clip of each action of the current version (4): gesturing is 143_25 ("Waving": the
#: left hand raised and waving, then both hands above the head), whose arms move far more than
#: 111_37's (``docs/format.md``).
CMU_CLIPS: dict[str, str] = {**V3_CMU_CLIPS, "gesturing": "143_25.bvh"}


@dataclass(frozen=True)
class Variant:
    """Size of a suite's sequences (``n_frames`` None: as long as the motion allows)."""

    name: str
    n_frames: int | None
    width: int
    height: int
    fps: float = 60.0
    images: str | None = "png"
    background_frames: int = 12
    #: Triangles of the recorded subject's mesh as drawn (None: the full skinned mesh;
    #: :func:`~mocap_gym.datasets.synthetic.subject_mesh.decimate_subject`).
    subject_faces: int | None = None


V1_VARIANTS: dict[str, Variant] = {
    "small": Variant("small", 10, 320, 240, images="png"),
    "full": Variant("full", 120, 640, 480, images="jpg"),
}
#: The current variants (version 2).
VARIANTS: dict[str, Variant] = {
    # 8,000 triangles: exact silhouettes within 0.995 mean IoU of the full mesh's at 192x144
    "small": Variant("small", 60, 192, 144, images="jpg", subject_faces=8000),
    "full": Variant("full", None, 640, 480, images="jpg"),
}


#: Version 3: the small variant at 320x240, where a hand is about 4 pixels wide (at 192x144 a
#: hand against the hip is lost to a lab segmentation's boundary errors).
V3_VARIANTS: dict[str, Variant] = {
    "small": Variant("small", 60, 320, 240, images="jpg", subject_faces=8000),
    "full": VARIANTS["full"],
}


@dataclass(frozen=True)
class Family:
    """A versioned suite definition: where the motion comes from and how it is cut."""

    name: str  #: versioned name, e.g. "builtin-v2"
    base: str  #: the name without its version, e.g. "builtin"
    version: int
    motion: str  #: "asset" (shipped CMU), "procedural" or "cmu" (user's BVH folder)
    windows: str  #: "energy" (maximal motion energy) or "fractions" (version 1)
    default_noise: str
    variants: dict[str, Variant]
    #: Seeds derive from ``seed_name/SEQUENCE`` (version 1 keeps its original seeds).
    seed_name: str
    #: Elbows and knees re-solved as the model's hinges (version 3; :func:`hinge_poses`).
    hinges: bool = False
    #: The CMU clip of each action (real-motion families).
    clips: Mapping[str, str] = field(default_factory=lambda: dict(V3_CMU_CLIPS))


FAMILIES: dict[str, Family] = {
    "builtin-v4": Family(
        "builtin-v4",
        "builtin",
        4,
        "asset",
        "energy",
        "lab",
        V3_VARIANTS,
        "builtin-v4",
        hinges=True,
        clips=CMU_CLIPS,
    ),
    "cmu-v4": Family(
        "cmu-v4",
        "cmu",
        4,
        "cmu",
        "energy",
        "lab",
        V3_VARIANTS,
        "cmu-v4",
        hinges=True,
        clips=CMU_CLIPS,
    ),
    "builtin-v3": Family(
        "builtin-v3", "builtin", 3, "asset", "energy", "lab", V3_VARIANTS, "builtin-v3", hinges=True
    ),
    "cmu-v3": Family(
        "cmu-v3", "cmu", 3, "cmu", "energy", "lab", V3_VARIANTS, "cmu-v3", hinges=True
    ),
    "builtin-v2": Family(
        "builtin-v2", "builtin", 2, "asset", "energy", "lab", VARIANTS, "builtin-v2"
    ),
    "procedural-v2": Family(
        "procedural-v2", "procedural", 2, "procedural", "energy", "lab", VARIANTS, "procedural-v2"
    ),
    "cmu-v2": Family("cmu-v2", "cmu", 2, "cmu", "energy", "lab", VARIANTS, "cmu-v2"),
    "builtin-v1": Family(
        "builtin-v1", "builtin", 1, "procedural", "fractions", "bgsub-v1", V1_VARIANTS, "builtin"
    ),
    "cmu-v1": Family("cmu-v1", "cmu", 1, "cmu", "fractions", "bgsub-v1", V1_VARIANTS, "cmu"),
}
#: Unversioned family names → their current version.
ALIASES: dict[str, str] = {"builtin": "builtin-v4", "procedural": "procedural-v2", "cmu": "cmu-v4"}


@dataclass(frozen=True)
class SequenceName:
    """A parsed ``SUITE[@NOISE]/SUBJECT_ACTION`` (:func:`parse_name`)."""

    family: Family
    variant: Variant
    noise: MaskNoise
    subject: str
    action: str

    @property
    def suite(self) -> str:
        """The canonical suite: versioned family, variant, and ``@noise`` unless the default."""
        at = "" if self.noise.name == self.family.default_noise else f"@{self.noise.name}"
        return f"{self.family.name}-{self.variant.name}{at}"

    @property
    def canonical(self) -> str:
        return f"{self.suite}/{self.subject}_{self.action}"

    @property
    def seed(self) -> int:
        """A fixed per-sequence seed (CRC-32 of the name without variant and noise: small and
        full of one sequence, and its noise levels, share their noise stream)."""
        return zlib.crc32(f"{self.family.seed_name}/{self.subject}_{self.action}".encode())


def suite_names() -> list[str]:
    """All suite names without a noise level: the current ones (``builtin-small``,
    ``builtin-full``, ``procedural-…``, ``cmu-…``), then the versioned ones (``builtin-v2-small``,
    …, ``builtin-v1-small``, ``cmu-v1-full``). Append ``@LEVEL`` for another mask noise."""
    out = [f"{a}-{v}" for a, fam in ALIASES.items() for v in FAMILIES[fam].variants]
    out += [f"{f}-{v}" for f, fam in FAMILIES.items() for v in fam.variants]
    return out


def _check_version(base: str) -> None:
    """ValueError listing a family's versions when ``base`` (``FAMILY-vN-VARIANT``) names a
    version of a known family that does not exist."""
    match = re.fullmatch(r"([a-z]+)-v(\d+)-([a-z]+)", base)
    if (
        not match
        or match.group(1) not in ALIASES
        or f"{match.group(1)}-v{match.group(2)}" in FAMILIES
    ):
        return
    family = match.group(1)
    versions = sorted(f.version for f in FAMILIES.values() if f.base == family)
    latest = FAMILIES[f"{family}-v{versions[-1]}"]
    variant = match.group(3) if match.group(3) in latest.variants else next(iter(latest.variants))
    raise ValueError(
        f"unknown suite {base!r}: {family} has no version {match.group(2)}; its versions are "
        f"{', '.join(f'v{v}' for v in versions)} ({family!r} alone means "
        f"{ALIASES[family].rpartition('-')[2]}), e.g. {latest.name}-{variant}"
    )


def _parse_suite(suite: str) -> tuple[Family, Variant, MaskNoise]:
    if not isinstance(suite, str):
        raise ValueError(f"a suite name is a string, got {suite!r}")
    base, at, noise = suite.partition("@")
    _check_version(base)
    if base not in suite_names():
        close = difflib.get_close_matches(base, suite_names(), n=3, cutoff=0.5)
        hint = f"; did you mean {', '.join(map(repr, close))}?" if close else ""
        families = [*ALIASES, *FAMILIES]
        variants = sorted({v for f in FAMILIES.values() for v in f.variants}, reverse=True)
        raise ValueError(
            f"unknown suite {base!r}; expected one of {suite_names()}: FAMILY-VARIANT with "
            f"FAMILY in {families}, VARIANT in {variants}, optionally @NOISE with NOISE in "
            f"{noise_names()}{hint}"
        )
    fam_name, _, variant = base.rpartition("-")
    family = FAMILIES[ALIASES.get(fam_name, fam_name)]
    if at and not noise:
        raise ValueError(f"suite {suite!r}: '@' must be followed by a noise level {noise_names()}")
    return family, family.variants[variant], get_noise(noise if at else family.default_noise)


def sequence_names(suite: str) -> list[str]:
    """The nine full names ``SUITE/S{1,2,3}_{walking,gesturing,boxing}`` of a suite."""
    _parse_suite(suite)
    return [f"{suite}/{s}_{a}" for s in SUBJECT_NAMES for a in ACTIONS]


def parse_name(name: str) -> SequenceName:
    """``"builtin-small@exact/S2_boxing"`` → :class:`SequenceName`; ValueError (listing the valid
    suites, variants, noise levels, subjects and actions) if any part is unknown."""
    if not isinstance(name, str) or name.count("/") != 1:
        raise ValueError(
            f"unknown sequence {name!r}; names are SUITE[@NOISE]/SUBJECT_ACTION with SUITE in "
            f"{suite_names()}"
        )
    suite, seq = name.split("/")
    family, variant, noise = _parse_suite(suite)
    subject, _, action = seq.partition("_")
    if subject not in SUBJECT_NAMES or action not in ACTIONS:
        known = [f"{s}_{a}" for s in SUBJECT_NAMES for a in ACTIONS]
        close = difflib.get_close_matches(seq, known, n=3, cutoff=0.6)
        hint = f"; did you mean {', '.join(repr(f'{suite}/{c}') for c in close)}?" if close else ""
        raise ValueError(
            f"unknown sequence {name!r}; names are SUITE/SUBJECT_ACTION with SUBJECT in "
            f"{list(SUBJECT_NAMES)}, ACTION in {list(ACTIONS)}{hint}"
        )
    return SequenceName(family, variant, noise, subject, action)


def split_name(name: str) -> tuple[str, str, str, Variant]:
    """``"cmu-small/S2_boxing"`` → (family without version, subject, action, variant)."""
    n = parse_name(name)
    return n.family.base, n.subject, n.action, n.variant
