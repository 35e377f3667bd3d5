"""Synthetic multi-view recordings: a subject moving in a scene, seen by a rig, segmented for real.

:func:`record` turns a motion (full poses (T, 51), mm / radians) performed by a recorded subject
(:data:`mocap_gym.body.mesh.SUBJECTS`, a shape different from the tracking model) into the
sequence a tracker consumes, the way a real studio does:

1. **Empty scene.** The :class:`~mocap_gym.datasets.synthetic.scene.Scene` is rendered once per camera
   (:meth:`~mocap_gym.rendering.scene_gl.SceneRenderer.render_background`); ``background_frames``
   noisy, flickering exposures of it train one per-pixel colour model per camera
   (:class:`~mocap_gym.datasets.synthetic.background.BackgroundModel`, Horprasert et al., paper §3.2).
2. **Frames.** Per frame the skinned subject (linear blend skinning of the MakeHuman mesh, with
   clothes and skin colours, :data:`~mocap_gym.datasets.synthetic.scene.SUBJECT_COLORS`) is rendered *in*
   the scene: the GL depth test lets clutter in front occlude it. Its cast shadow (its vertices
   projected onto the floor along the main light, per-part hulls, a soft penumbra) darkens the
   floor towards the floor's look without the main light. The subject's pixels are pasted over
   the shadowed empty scene. ``subject_faces`` draws a decimated copy of the mesh instead
   (:mod:`~mocap_gym.datasets.synthetic.subject_mesh`: small images); the shadow and the
   ground truth stay the full mesh's.
3. **Sensor.** Per-pixel Gaussian noise (``noise_std`` grey levels) and a per-frame, per-camera
   gain flicker (``flicker_std``); optional motion blur (``motion_blur`` sub-frame exposures
   averaged over the interval before each frame; 1 = none, the default).
4. **Masks.** The foreground masks are the background model's output on those images: they
   carry realistic holes where the subject's colour matches the scene, speckle, and shadow
   remnants. ``ideal_masks=True`` stores the exact visible silhouettes instead (the subject's
   pixels that the scene does not hide: what a perfect segmentation would give). Either way the
   exact visible silhouettes are kept as ``ideal_masks/{cam}/{t:06d}.png`` next to the masks
   (``store_ideal``; read them with :func:`load_ideal_masks`) and the metadata reports the
   masks' quality against them (IoU, precision, recall per camera).

Ground truth per frame (``ground_truth.npz``): the 51-DOF pose, the 15 HumanEva virtual joints
(mm) of the *recorded subject's* body (:meth:`~mocap_gym.body.mesh.BodyModel.markers`), valid
flags (all frames valid), and the **initial pose**: the ground-truth pose of frame 0, the
"given initial pose" the paper starts every tracker from (``docs/format.md``). Ground truth is pure numpy
and therefore identical on every machine; images and masks depend on the GL rasteriser (Mesa
llvmpipe, a GPU driver) in the last bits.

Randomness: one integer ``seed``; the background training frames and every frame's sensor noise
draw from independent streams ``numpy.random.default_rng([seed, stream, t])``, so a frame's noise
does not depend on how many frames were generated before it.

Everything is written through :class:`~mocap_gym.datasets.formats.disk.SequenceWriter`: an interrupted
recording leaves only a ``NAME.partial`` folder that no reader accepts.
"""

from __future__ import annotations

import dataclasses
import os
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from mocap_gym.body.mesh import SubjectShape, load_body
from mocap_gym.body.skeleton import check_full_poses
from mocap_gym.datasets.formats.disk import DiskSequence, SequenceWriter, load_sequence
from mocap_gym.datasets.synthetic.background import BackgroundModel
from mocap_gym.datasets.synthetic.scene import Scene, make_scene, subject_vertex_colors
from mocap_gym.datasets.synthetic.subject_mesh import decimate_subject
from mocap_gym.rendering.scene_gl import SceneRenderer

__all__ = [
    "RECORDING_VERSION",
    "SensorModel",
    "load_ideal_masks",
    "mask_quality",
    "record",
]

#: Bump when a change to the recording pipeline changes its output (invalidates caches).
RECORDING_VERSION = 1
_STREAM_BACKGROUND = 1
_STREAM_FRAME = 2


@dataclass(frozen=True)
class SensorModel:
    """The camera sensor: additive noise and per-frame gain flicker.

    ===============  =======  =========================================================
    field            default  meaning
    ===============  =======  =========================================================
    ``noise_std``    2.5      per-pixel, per-channel Gaussian noise, grey levels (0-255)
    ``flicker_std``  0.008    per-frame, per-camera gain: ``1 + flicker_std * N(0, 1)``
    ``grey``         False    grey cameras (HumanEva's BW1-BW4): luminance in 3 channels
    ===============  =======  =========================================================
    """

    noise_std: float = 2.5
    flicker_std: float = 0.008
    grey: bool = False

    def __post_init__(self) -> None:
        for f in ("noise_std", "flicker_std"):
            v = getattr(self, f)
            if not (np.isfinite(v) and 0 <= v <= 50):
                raise ValueError(f"SensorModel.{f} must be in [0, 50], got {v!r}")

    def expose(self, rgb: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """Noisy exposures of clean images rgb (V, H, W, 3) uint8 → (V, H, W, 3) uint8."""
        x = rgb.astype(np.float32)
        if self.grey:
            y = x @ np.array([0.299, 0.587, 0.114], np.float32)
            x = np.repeat(y[..., None], 3, axis=-1)
        gain = 1.0 + self.flicker_std * rng.standard_normal(x.shape[0]).astype(np.float32)
        x *= gain[:, None, None, None]
        if self.noise_std > 0:
            noise = rng.standard_normal(x.shape[:3] if self.grey else x.shape, dtype=np.float32)
            if self.grey:
                noise = noise[..., None]
            x += self.noise_std * noise
        return np.clip(np.rint(x), 0, 255).astype(np.uint8)


def mask_quality(masks: np.ndarray, ideal: np.ndarray) -> dict[str, np.ndarray]:
    """Per-image IoU, precision and recall of masks against ideal masks, both (..., H, W) bool.

    Returns arrays of shape (...): ``iou = |M ∧ I| / |M ∨ I|`` (1 when both are empty),
    ``precision = |M ∧ I| / |M|`` (1 when M is empty), ``recall = |M ∧ I| / |I|`` (1 when I is
    empty).
    """
    m = np.asarray(masks, bool)
    i = np.asarray(ideal, bool)
    inter = (m & i).sum(axis=(-2, -1)).astype(np.float64)
    union = (m | i).sum(axis=(-2, -1)).astype(np.float64)
    nm = m.sum(axis=(-2, -1)).astype(np.float64)
    ni = i.sum(axis=(-2, -1)).astype(np.float64)
    with np.errstate(invalid="ignore", divide="ignore"):
        iou = np.where(union > 0, inter / union, 1.0)
        precision = np.where(nm > 0, inter / nm, 1.0)
        recall = np.where(ni > 0, inter / ni, 1.0)
    return {"iou": iou, "precision": precision, "recall": recall}


def _body(subject: str | SubjectShape):
    return load_body(subject)


def _gl_info() -> dict[str, Any]:
    from mocap_gym.rendering.gl import gl_platform

    info: dict[str, Any] = {"platform": gl_platform()}
    try:  # the context is current after a render; names the rasteriser (llvmpipe, a GPU)
        from OpenGL.GL import GL_RENDERER, GL_VERSION, glGetString

        info["renderer"] = glGetString(GL_RENDERER).decode(errors="replace")
        info["version"] = glGetString(GL_VERSION).decode(errors="replace")
    except Exception as exc:  # informative only: the recording is valid without it
        info["renderer"] = f"unknown ({type(exc).__name__})"
    return info


def _ideal_dir(root: Path, cam: str) -> Path:
    return root / "ideal_masks" / cam


def load_ideal_masks(seq: DiskSequence | str | os.PathLike[str], t: int) -> np.ndarray:
    """Frame t's exact visible silhouettes (V, H, W) bool of a recording made with ``store_ideal``."""
    if not isinstance(seq, DiskSequence):
        seq = load_sequence(seq, cache_size=1)
    t = seq._check_frame(t)
    out = []
    for cam in seq.meta["cameras"]:
        p = _ideal_dir(seq.path, cam) / f"{t:06d}.png"
        img = cv2.imread(str(p), cv2.IMREAD_GRAYSCALE)
        if img is None:
            raise ValueError(
                f"{p}: missing or unreadable ideal mask (was the sequence recorded with "
                f"store_ideal=True?)"
            )
        out.append(img > 127)
    return np.stack(out)


def record(
    poses: np.ndarray,
    subject: str | SubjectShape,
    rig: Any,
    scene: Scene | None = None,
    *,
    seed: int,
    out: str | os.PathLike[str],
    fps: float = 60.0,
    name: str | None = None,
    ideal_masks: bool = False,
    store_ideal: bool = True,
    images: str | None = "png",
    sensor: SensorModel | None = None,
    background: BackgroundModel | None = None,
    background_frames: int = 12,
    motion_blur: int = 1,
    supersample: int = 1,
    shadows: bool = True,
    subject_faces: int | None = None,
    renderer: SceneRenderer | None = None,
    metadata: dict | None = None,
    overwrite: bool = False,
    progress: bool = False,
    on_frame: Callable[[int], None] | None = None,
) -> DiskSequence:
    """Record a synthetic multi-view sequence (see the module docstring); returns it, lazily read.

    ======================  ==============  =========  ===========================================
    parameter               type            default    meaning
    ======================  ==============  =========  ===========================================
    ``poses``               (T, 51) float              ground-truth full poses, mm / radians
    ``subject``             str | Shape                recorded subject (``"S1"``, ``"S2"``, …)
    ``rig``                 CameraRig                  cameras (one image size)
    ``scene``               Scene | None    lab(0)     background scene (:func:`make_scene`)
    ``seed``                int                        sensor noise and flicker
    ``out``                 path                       the sequence folder to write
    ``fps``                 float           60         frame rate of ``poses``
    ``name``                str             folder     sequence name stored in ``meta.json``
    ``ideal_masks``         bool            False      store exact silhouettes as the masks
    ``store_ideal``         bool            True       also keep ``ideal_masks/`` (ground truth)
    ``images``              str | None      "png"      camera images: None, png, jpg, mp4, avi
    ``sensor``              SensorModel     default    noise and flicker
    ``background``          BackgroundModel default    the segmentation (unfitted parameters)
    ``background_frames``   int             12         K empty-scene exposures to fit it on
    ``motion_blur``         int             1          sub-frame exposures per frame (1 = none)
    ``supersample``         int             1          GL canvas scale (anti-aliasing)
    ``shadows``             bool            True       clutter shadow map and subject's shadow
    ``subject_faces``       int | None      None       draw a decimated subject mesh of that many
                                                       triangles (``subject_mesh``; its shadow
                                                       and ground truth stay the full mesh's)
    ``renderer``            SceneRenderer   None       reuse one (same rig and scene) across calls
    ``metadata``            dict            {}         extra JSON fields (motion source, suite…)
    ``overwrite``           bool            False      replace an existing folder
    ``progress``            bool            False      tqdm progress bar
    ``on_frame``            callable        None       called with t after each frame (tests)
    ======================  ==============  =========  ===========================================
    """
    from tqdm import tqdm

    poses = check_full_poses(poses)
    if not np.all(np.isfinite(poses)):
        raise ValueError("poses must be finite (T, 51) full poses")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)):
        raise ValueError(f"seed must be an integer, got {seed!r}")
    if isinstance(motion_blur, bool) or not isinstance(motion_blur, (int, np.integer)):
        raise ValueError(f"motion_blur must be a positive integer, got {motion_blur!r}")
    if not 1 <= motion_blur <= 16:
        raise ValueError(f"motion_blur must be in 1..16 sub-frames, got {motion_blur}")
    if background_frames < 2:
        raise ValueError(f"background_frames must be >= 2, got {background_frames}")
    body = _body(subject)
    subject_name = body.shape.name
    scene = make_scene(0) if scene is None else scene
    sensor = SensorModel() if sensor is None else sensor
    bg_params = BackgroundModel() if background is None else background
    markers = body.markers(poses)
    T = len(poses)
    own = renderer is None
    if renderer is None:
        renderer = SceneRenderer(rig, scene, supersample=supersample, shadows=shadows)
    elif renderer.scene is not scene or not renderer.rig.allclose(rig):
        raise ValueError("renderer= was built for another scene or rig; pass the same ones")
    cams = [c.name for c in rig.cameras]
    colors = subject_vertex_colors(body.parts)
    drawn = None  # the full mesh
    if subject_faces is not None:
        drawn = decimate_subject(subject, subject_faces)
    t0 = time.perf_counter()
    try:
        bg = renderer.render_background()
        rng_bg = np.random.default_rng([int(seed), _STREAM_BACKGROUND])
        exposures = np.stack([sensor.expose(bg.rgb, rng_bg) for _ in range(background_frames)])
        models = []
        if not ideal_masks:
            for v in range(len(cams)):
                models.append(dataclasses.replace(bg_params).fit(exposures[:, v]))
        del exposures
        quality = {k: np.zeros((T, len(cams))) for k in ("iou", "precision", "recall")}
        areas = np.zeros((T, len(cams)), np.int64)
        meta = {
            "generator": "mocap_gym.datasets.recording",
            "recording_version": RECORDING_VERSION,
            "seed": int(seed),
            "subject_height_mm": round(body.height, 1),
            "scene": {"seed": scene.seed, "fingerprint": scene.fingerprint()},
            "sensor": dataclasses.asdict(sensor),
            "masks_from": "ideal" if ideal_masks else "background_subtraction",
            "background_model": None if ideal_masks else _bg_params(bg_params),
            "background_frames": int(background_frames),
            "motion_blur": int(motion_blur),
            "supersample": int(renderer.supersample),
            "shadows": bool(renderer.shadows),
            "initial_pose": "ground-truth pose of frame 0 (ground_truth.npz 'initial_pose')",
            "ideal_masks": "ideal_masks/{cam}/{t:06d}.png" if store_ideal else None,
            **(metadata or {}),
        }
        if drawn is not None:  # (not named for the full mesh: older recordings' meta.json)
            meta["subject_faces"] = len(drawn[1])
        with SequenceWriter(
            out, rig, fps=fps, name=name, subject=subject_name, images=images,
            metadata=meta, overwrite=overwrite,
        ) as w:  # fmt: skip
            if store_ideal:
                for cam in cams:
                    _ideal_dir(w.partial, cam).mkdir(parents=True)
            verts = body.skin(poses)  # (T, P, 3): a few MB a frame at most; chunk if long
            for t in tqdm(range(T), desc=f"recording {w.name}", disable=not progress):
                clean, visible = _frame(
                    renderer, body, poses, verts, t, motion_blur, colors, bg, drawn
                )
                rng = np.random.default_rng([int(seed), _STREAM_FRAME, t])
                img = sensor.expose(clean, rng)
                if ideal_masks:
                    masks = visible
                else:
                    masks = np.stack([models[v].foreground(img[v]) for v in range(len(cams))])
                q = mask_quality(masks, visible)
                for k in quality:
                    quality[k][t] = q[k]
                areas[t] = visible.sum(axis=(1, 2))
                bgr = img[..., ::-1]
                w.add_frame(t, masks, images=None if images is None else bgr)
                if store_ideal:
                    for v, cam in enumerate(cams):
                        p = _ideal_dir(w.partial, cam) / f"{t:06d}.png"
                        if not cv2.imwrite(str(p), visible[v].astype(np.uint8) * 255,
                                           [cv2.IMWRITE_PNG_BILEVEL, 1]):  # fmt: skip
                            raise ValueError(f"{p}: OpenCV could not write the image")
                if on_frame is not None:
                    on_frame(t)
            w.metadata["mask_quality"] = _summary(quality, areas, cams)
            w.metadata["gl"] = _gl_info()
            w.metadata["seconds"] = round(time.perf_counter() - t0, 2)
            w.set_ground_truth(markers, valid=np.ones(T, bool), poses=poses, initial_pose=poses[0])
    finally:
        if own:
            renderer.close()
    return load_sequence(out)


def _bg_params(model: BackgroundModel) -> dict:
    return {f.name: getattr(model, f.name) for f in dataclasses.fields(model)}


def _frame(renderer, body, poses, verts, t, motion_blur, colors, bg, drawn=None):
    """Clean image (V, H, W, 3) uint8 and the exact visible silhouette (V, H, W) of frame t.

    ``drawn``: None (draw the full mesh) or (vertex index (P,), faces (F, 3)) of a decimated
    one; the subject's shadow is cast by the full mesh either way.
    """
    faces, index = body.faces, slice(None)
    if drawn is not None:
        index, faces = drawn
        colors = colors[index]
    if motion_blur > 1 and t > 0:
        # sub-frame poses over the interval (t-1, t]; linear in the pose vector (small steps)
        a = (np.arange(1, motion_blur + 1) / motion_blur)[:, None]
        sub = body.skin((1 - a) * poses[t - 1] + a * poses[t])
    else:
        sub = verts[t : t + 1]
    acc = None
    visible = None
    for k, v in enumerate(sub):
        subj = renderer.render_subject(v[index], faces, colors)
        back = bg.rgb.astype(np.float32)
        if renderer.shadows:
            s = renderer.shadow(v, body.parts) * bg.floor
            back += s[..., None] * (bg.shadowed.astype(np.float32) - back)
        img, vis = subj.composite(back, bg.depth)
        acc = img if acc is None else acc + img
        if k == len(sub) - 1:
            visible = vis
    assert acc is not None and visible is not None
    clean = np.clip(np.rint(acc / len(sub)), 0, 255).astype(np.uint8)
    return clean, visible


def _summary(quality: dict[str, np.ndarray], areas: np.ndarray, cams: list[str]) -> dict:
    """Mask quality for meta.json: means over frames, per camera and overall."""
    seen = areas > 0
    out: dict[str, Any] = {"reference": "exact visible silhouettes (ideal masks)"}
    for k, a in quality.items():
        vals = a[seen] if seen.any() else a.ravel()
        out[f"{k}_mean"] = round(float(vals.mean()), 4)
        out[f"{k}_min"] = round(float(vals.min()), 4)
        out[f"{k}_per_camera"] = {
            c: round(float(a[seen[:, v], v].mean()) if seen[:, v].any() else 1.0, 4)
            for v, c in enumerate(cams)
        }
    out["subject_area_px_mean"] = round(float(areas.mean()), 1)
    return out
