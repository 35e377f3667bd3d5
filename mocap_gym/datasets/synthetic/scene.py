"""The background scene of synthetic recordings: a textured lab with floor, walls, clutter, lights.

:func:`make_scene` builds a :class:`Scene` from a seed, deterministically and without files: a
tiled floor and plaster walls whose textures are generated procedurally (tiles with grout and
per-tile tone jitter, value noise, posters), clutter at fixed positions around, but never on, the
capture area (the square ``|x|, |y| <= 1300`` mm that the default rig covers: root within ±1 m
plus the body around it), and lights. Some clutter stands between a camera of the default rig
(:func:`mocap_gym.cameras.default_rig`) and the capture area, low enough to hide the legs or
slim enough to hide a strip of the body, so recorded masks have real occlusions.

Colours are partly those of the recorded subject (:data:`SUBJECT_COLORS`: shirt, trousers,
skin, shoes), as in a real lab: a wall in the shirt's blue-grey, a skirting board like the
trousers, a wooden table and tiles near the skin tone. Background subtraction then leaves
realistic holes where the subject passes in front of them.

Colours: the subject wears a blue shirt, dark trousers and shoes, skin on the head, forearms
and hands (:func:`subject_vertex_colors`).

The GL renderer of a scene is :class:`mocap_gym.rendering.scene_gl.SceneRenderer` (with
:class:`~mocap_gym.rendering.scene_gl.Background` and
:class:`~mocap_gym.rendering.scene_gl.SubjectRender`).

Units: mm; world frame Z up (floor at ``z = 0``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import cv2
import numpy as np

__all__ = [
    "SUBJECT_COLORS",
    "Box",
    "Cylinder",
    "Scene",
    "make_scene",
    "subject_vertex_colors",
]

#: Linear RGB colours of the recorded subject's clothes and skin, by body region.
SUBJECT_COLORS: dict[str, tuple[float, float, float]] = {
    "shirt": (0.24, 0.32, 0.52),
    "trousers": (0.13, 0.13, 0.16),
    "skin": (0.78, 0.57, 0.47),
    "shoes": (0.06, 0.05, 0.05),
}
#: Body region of each skeleton part (index = joint order of mocap_gym.body.skeleton.JOINTS).
_PART_REGIONS: tuple[str, ...] = (
    "trousers",  # Root (pelvis)
    "shirt",  # BottomSpine
    "shirt",  # UpperSpine
    "skin",  # Neck (head)
    "shirt",  # LShoulder (upper arm)
    "skin",  # LElbow (forearm: short sleeves)
    "skin",  # LWrist (hand)
    "shirt",
    "skin",
    "skin",
    "trousers",  # LHip (thigh)
    "trousers",  # LKnee (shank)
    "shoes",  # LAnkle (foot)
    "trousers",
    "trousers",
    "shoes",
)


def subject_vertex_colors(parts: np.ndarray) -> np.ndarray:
    """Per-vertex RGBA (V, 4) float32 of the recorded subject from part labels ``parts`` (V,)."""
    table = np.array([(*SUBJECT_COLORS[r], 1.0) for r in _PART_REGIONS], dtype=np.float32)
    return table[np.asarray(parts, dtype=np.int64)]


# ----------------------------------------------------------------------------------- geometry
@dataclass(frozen=True)
class Box:
    """An axis-aligned (then turned by ``yaw`` rad about Z) box standing on ``z0``; mm."""

    name: str
    center: tuple[float, float]  # (x, y) of the footprint centre
    size: tuple[float, float, float]  # (dx, dy, dz)
    color: tuple[float, float, float]
    yaw: float = 0.0
    z0: float = 0.0


@dataclass(frozen=True)
class Cylinder:
    """A vertical cylinder standing on ``z0``; mm."""

    name: str
    center: tuple[float, float]
    radius: float
    height: float
    color: tuple[float, float, float]
    z0: float = 0.0


@dataclass(frozen=True)
class Scene:
    """A background scene: room, textures, clutter and lights (build it with :func:`make_scene`).

    ``floor_texture`` and ``wall_texture`` are (H, W, 3) uint8 RGB images; ``floor_tile_mm`` is
    the floor length one texture repeat covers. ``light_direction`` is the direction the main
    (shadow-casting) light travels, world frame.
    """

    seed: int
    room: tuple[float, float, float]  # (size x, size y, wall height) mm, centred on the origin
    floor_texture: np.ndarray = field(repr=False)
    floor_tile_mm: float
    wall_texture: np.ndarray = field(repr=False)
    wall_tile_mm: float
    clutter: tuple[Box | Cylinder, ...]
    light_direction: tuple[float, float, float] = (0.35, 0.45, -0.82)
    light_intensity: float = 2.6
    fill_direction: tuple[float, float, float] = (-0.5, -0.3, -0.6)
    fill_intensity: float = 0.8
    ambient: float = 0.3
    sky_color: tuple[float, float, float] = (0.55, 0.55, 0.57)

    def fingerprint(self) -> str:
        """A short hash of everything that changes the rendered images (for cache keys)."""
        import hashlib

        h = hashlib.sha256()
        h.update(repr((self.seed, self.room, self.floor_tile_mm, self.wall_tile_mm)).encode())
        h.update(repr((self.clutter, self.light_direction, self.light_intensity)).encode())
        h.update(repr((self.fill_direction, self.fill_intensity, self.ambient)).encode())
        h.update(repr(self.sky_color).encode())
        h.update(self.floor_texture.tobytes())
        h.update(self.wall_texture.tobytes())
        return h.hexdigest()[:16]


def _value_noise(rng: np.random.Generator, size: int, octaves: tuple[int, ...]) -> np.ndarray:
    """Tileable fractal value noise (size, size) float32 in about [-1, 1]."""
    out = np.zeros((size, size), np.float32)
    amp, total = 1.0, 0.0
    for cells in octaves:
        g = rng.standard_normal((cells, cells)).astype(np.float32)
        g = np.pad(g, ((0, 1), (0, 1)), mode="wrap")  # wrap for a seamless repeat
        up = cv2.resize(
            g, (size + size // cells, size + size // cells), interpolation=cv2.INTER_CUBIC
        )
        out += amp * up[:size, :size]
        total += amp
        amp *= 0.55
    return out / total


def _floor_texture(rng: np.random.Generator, size: int = 512, tiles: int = 4) -> np.ndarray:
    """Ceramic tiles: two tones (one near the subject's skin), jitter, grout, noise; RGB uint8."""
    tones = np.array([[0.62, 0.60, 0.56], [0.70, 0.55, 0.46]], np.float32)  # grey stone, terracotta
    n = size // tiles
    img = np.zeros((size, size, 3), np.float32)
    for i in range(tiles):
        for j in range(tiles):
            tone = tones[(i + j) % 2] * (1.0 + 0.06 * rng.standard_normal())
            img[i * n : (i + 1) * n, j * n : (j + 1) * n] = tone
    noise = _value_noise(rng, size, (8, 32, 128))
    img *= (1.0 + 0.10 * noise)[..., None]
    grout = np.zeros((size, size), bool)
    w = max(2, size // 160)
    for k in range(tiles):
        grout[k * n : k * n + w, :] = True
        grout[:, k * n : k * n + w] = True
    img[grout] = (0.32, 0.31, 0.30)
    return (np.clip(img, 0, 1) ** (1 / 2.2) * 255).astype(np.uint8)


def _wall_texture(rng: np.random.Generator, size: int = 512) -> np.ndarray:
    """Plaster wall: upper half light, lower half the shirt's blue-grey, dark skirting, posters.

    The texture spans the wall height (rows: top to bottom) over one repeat of ``wall_tile_mm``.
    """
    img = np.empty((size, size, 3), np.float32)
    img[:] = (0.72, 0.71, 0.66)
    lower = int(size * 0.55)
    img[lower:] = (0.36, 0.45, 0.47)  # blue-green grey, near the shirt
    img[int(size * 0.95) :] = np.array(SUBJECT_COLORS["trousers"]) * 1.2  # skirting board
    img[lower - 3 : lower + 3] = (0.5, 0.5, 0.5)
    for _ in range(3):  # posters in the upper half
        ph, pw = rng.integers(size // 8, size // 4, 2)
        y0 = rng.integers(size // 10, lower - ph - 4)
        x0 = rng.integers(0, size - pw)
        base = rng.uniform(0.15, 0.85, 3)
        img[y0 : y0 + ph, x0 : x0 + pw] = base
        stripe = rng.integers(2, 6)
        img[y0 : y0 + ph : stripe * 4, x0 : x0 + pw] *= 0.6
    noise = _value_noise(rng, size, (16, 64, 256))
    img *= (1.0 + 0.06 * noise)[..., None]
    return (np.clip(img, 0, 1) ** (1 / 2.2) * 255).astype(np.uint8)


def make_scene(seed: int = 0) -> Scene:
    """The default lab scene, deterministic in ``seed`` (textures and small clutter offsets).

    Clutter (footprint centres, mm; all outside the capture square ``|x|, |y| <= 1300``):

    ==========  ==================  ===================================================
    object      where               role
    ==========  ==================  ===================================================
    bin         (1650, -750)        0.8 m cylinder near BW1's line of sight: hides the legs
                                    when the subject walks to the +x, -y side
    column      (-1800, 700)        2.1 m slim pillar near BW3's line of sight: a vertical
                                    strip of the subject on the -x, +y side
    crate       (250, 1800)         0.75 m box in front of BW2, skin-coloured cardboard
    table       (2300, 2100)        wooden table (top + legs), skin-like colour
    boxes       (-2400, 2300)       a stack of two boxes, one in the shirt's colour
    cabinet     (-2500, -2600)      1.8 m tall cabinet in the trousers' colour
    chair       (2600, -2500)       a low stool
    ==========  ==================  ===================================================
    """
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)):
        raise ValueError(f"scene seed must be an integer, got {seed!r}")
    rng = np.random.default_rng([int(seed), 0x5CE7E])
    jitter = rng.uniform(-60, 60, (8, 2))  # small, seed-dependent clutter offsets (mm)

    def at(k: int, x: float, y: float) -> tuple[float, float]:
        return (float(x + jitter[k, 0]), float(y + jitter[k, 1]))

    wood = (0.62, 0.42, 0.28)
    clutter: list[Box | Cylinder] = [
        Cylinder("bin", at(0, 1650, -750), 190.0, 800.0, (0.55, 0.56, 0.52)),
        Cylinder("column", at(1, -1800, 700), 110.0, 2100.0, (0.70, 0.68, 0.62)),
        Box("crate", at(2, 250, 1800), (700, 500, 750), (0.66, 0.50, 0.38), yaw=0.2),
        Box("table top", at(3, 2300, 2100), (1600, 800, 40), wood, yaw=0.6, z0=720),
        Box("boxes low", at(4, -2400, 2300), (800, 600, 600), (0.45, 0.38, 0.30), yaw=-0.3),
        Box(
            "boxes high",
            at(4, -2380, 2290),
            (600, 500, 450),
            SUBJECT_COLORS["shirt"],
            yaw=-0.1,
            z0=600,
        ),
        Box("cabinet", at(5, -2500, -2600), (1000, 500, 1800), (0.16, 0.16, 0.19), yaw=0.7),
        Box("stool", at(6, 2600, -2500), (450, 450, 480), (0.35, 0.20, 0.15), yaw=0.3),
    ]
    # table legs under the top's corners
    top = clutter[3]
    assert isinstance(top, Box)
    c, s = math.cos(top.yaw), math.sin(top.yaw)
    for k, (dx, dy) in enumerate(((-1, -1), (-1, 1), (1, -1), (1, 1))):
        lx, ly = dx * (top.size[0] / 2 - 60), dy * (top.size[1] / 2 - 60)
        x = top.center[0] + c * lx - s * ly
        y = top.center[1] + s * lx + c * ly
        clutter.append(Box(f"table leg {k}", (x, y), (50, 50, 720), wood, yaw=top.yaw))
    return Scene(
        seed=int(seed),
        room=(11000.0, 11000.0, 4000.0),
        floor_texture=_floor_texture(rng),
        floor_tile_mm=2400.0,  # 4 x 4 tiles of 600 mm per repeat
        wall_texture=_wall_texture(rng),
        wall_tile_mm=4000.0,
        clutter=tuple(clutter),
    )
