"""A rig of V calibrated cameras, batched projection, and the rig file format.

Projection of a batch of N candidates' P points into all V cameras uses parameters stacked once
at construction. The default ``method="numba"`` runs one fused compiled pass (``_kernels.py``;
its timings: ``docs/performance.md``); the ``"numpy"`` reference is one matrix product (all
rotations stacked into a (3V, 3) matrix) followed by Bouguet's distortion evaluated elementwise
on (N, V, P) arrays. See :mod:`mocap_gym.cameras.camera` for the model and the pixel convention
(0-based, pixel centres at integer coordinates, as in OpenCV and Bouguet).

FORMAT
------
A rig file is UTF-8 JSON::

    {
      "format": "mocap_gym.rig",
      "version": 1,
      "units": "mm",
      "cameras": [
        {
          "name": "BW1",                         # unique, non-empty string
          "width": 640, "height": 480,           # image size, pixels (positive integers)
          "fc": [fx, fy],                        # focal lengths, pixels (> 0)
          "cc": [cx, cy],                        # principal point, pixels; pixel centres at
                                                 #   integer coordinates, (0, 0) = centre of the
                                                 #   top-left pixel
          "alpha_c": 0.0,                        # skew: u = fx*(xd + alpha_c*yd) + cx
          "kc": [k1, k2, p1, p2, k3],            # Bouguet / OpenCV distortion coefficients
          "R": [[r11, r12, r13], [r21, r22, r23], [r31, r32, r33]],   # rows; world -> camera
          "T": [tx, ty, tz]                      # mm; Xc = R X + T
        }
      ]
    }

* ``format`` must be exactly ``"mocap_gym.rig"``, ``version`` ``1``, ``units`` ``"mm"``.
* World frame: millimetres, Z up. Camera frame: x right, y down, z forward (optical axis).
* Every camera field is required; unknown keys are an error (they usually mean a typo), and so
  is a key repeated within one object. Numeric fields hold JSON numbers: booleans, strings,
  ``null`` and the non-standard ``NaN``/``Infinity`` tokens are refused.
  ``R`` must be orthonormal with determinant +1 (tolerance 1e-4).
* The model is Bouguet's ``project_points2`` (identical to HumanEva's ``.cal`` files and to
  OpenCV's 5-coefficient model plus skew).
* Numbers are written with Python's shortest round-trip repr, so save/load is exact.

A malformed file raises ``ValueError`` naming the file, the camera (index and name) and the
missing or bad field.
"""

from __future__ import annotations

import json
import os
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from mocap_gym.cameras.camera import Camera, FloatArray, distort_project, stack_cameras

__all__ = ["CAMERA_FIELDS", "RIG_FORMAT", "RIG_VERSION", "CameraRig", "read_json_strict"]

RIG_FORMAT = "mocap_gym.rig"
RIG_VERSION = 1
#: Required keys of one camera record in a rig file, in the order they are written.
CAMERA_FIELDS = ("name", "width", "height", "fc", "cc", "alpha_c", "kc", "R", "T")


def read_json_strict(path: str | os.PathLike[str]) -> Any:
    """Parse a UTF-8 JSON file, refusing what :func:`json.loads` lets through silently.

    A key repeated in one object (the last one would silently win) raises ``ValueError`` naming
    the file, as do bytes that are not UTF-8 and malformed JSON. The non-standard tokens ``NaN``
    and ``Infinity`` are parsed (as Python's ``json`` does) so that the field check that follows
    can name the field holding them.
    """
    p = Path(path)

    def pairs(items: list[tuple[str, Any]]) -> dict[str, Any]:
        out: dict[str, Any] = {}
        for k, v in items:
            if k in out:
                raise ValueError(f"{p}: key {k!r} appears twice in one JSON object")
            out[k] = v
        return out

    try:
        text = p.read_text(encoding="utf-8")
    except UnicodeDecodeError as exc:
        raise ValueError(f"{p}: not UTF-8 text ({exc})") from exc
    try:
        return json.loads(text, object_pairs_hook=pairs)
    except json.JSONDecodeError as exc:
        raise ValueError(f"{p}: not valid JSON ({exc})") from exc


@dataclass(frozen=True)
class _Stacked:
    """Rig parameters stacked for batched projection, in one dtype."""

    M: FloatArray  # (3V, 3): rows c*V + v = R[v, c, :]
    t: FloatArray  # (3V, 1): T component-major
    fc: FloatArray  # (V, 1, 2)
    cc: FloatArray  # (V, 1, 2)
    alpha_c: FloatArray  # (V, 1)
    kc: FloatArray  # (V, 1, 5)


def _stack_for_dtype(params: Mapping[str, NDArray[np.float64]], dtype: np.dtype[Any]) -> _Stacked:
    R, T = params["R"], params["T"]
    V = R.shape[0]
    return _Stacked(
        M=np.ascontiguousarray(R.transpose(1, 0, 2).reshape(3 * V, 3), dtype=dtype),
        t=np.ascontiguousarray(T.T.reshape(3 * V, 1), dtype=dtype),
        fc=params["fc"][:, None, :].astype(dtype),
        cc=params["cc"][:, None, :].astype(dtype),
        alpha_c=params["alpha_c"][:, None].astype(dtype),
        kc=params["kc"][:, None, :].astype(dtype),
    )


@dataclass(frozen=True, eq=False)
class CameraRig:
    """An ordered, immutable tuple of V cameras (sizes may differ), with batched projection.

    ``rig[i]`` or ``rig["BW1"]`` gives a camera; ``len(rig)`` is V; iteration is in order.
    Stacked parameters (``R`` (V, 3, 3), ``T`` (V, 3), ``fc``/``cc`` (V, 2), ``alpha_c`` (V,),
    ``kc`` (V, 5), ``sizes`` (V, 2) as ``[width, height]``) are computed once at construction.
    """

    cameras: tuple[Camera, ...]
    _params: dict[str, NDArray[np.float64]] = field(init=False, repr=False, compare=False)
    _stacked: dict[np.dtype[Any], _Stacked] = field(init=False, repr=False, compare=False)
    _kernel_params: dict[np.dtype[Any], dict[str, FloatArray]] = field(
        init=False, repr=False, compare=False
    )

    def __post_init__(self) -> None:
        cams = tuple(self.cameras)
        if not cams:
            raise ValueError("CameraRig: needs at least one camera, got none")
        for i, c in enumerate(cams):
            if not isinstance(c, Camera):
                raise ValueError(f"CameraRig: item {i} must be a Camera, got {type(c).__name__}")
        names = [c.name for c in cams]
        dupes = sorted({n for n in names if names.count(n) > 1})
        if dupes:
            raise ValueError(f"CameraRig: camera names must be unique, got duplicates {dupes}")
        object.__setattr__(self, "cameras", cams)
        params = stack_cameras(cams)
        for a in params.values():
            a.setflags(write=False)
        object.__setattr__(self, "_params", params)
        object.__setattr__(
            self,
            "_stacked",
            {
                np.dtype(dt): _stack_for_dtype(params, np.dtype(dt))
                for dt in (np.float64, np.float32)
            },
        )
        object.__setattr__(
            self,
            "_kernel_params",
            {
                np.dtype(dt): {
                    k: np.ascontiguousarray(params[k], dtype=dt)
                    for k in ("R", "T", "fc", "cc", "alpha_c", "kc")
                }
                for dt in (np.float64, np.float32)
            },
        )

    # ------------------------------------------------------------------ container protocol
    def __len__(self) -> int:
        return len(self.cameras)

    def __iter__(self) -> Iterator[Camera]:
        return iter(self.cameras)

    def __getitem__(self, key: int | str) -> Camera:
        if isinstance(key, str):
            for c in self.cameras:
                if c.name == key:
                    return c
            raise KeyError(f"no camera named {key!r}; cameras: {list(self.names)}")
        return self.cameras[key]

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, CameraRig):
            return NotImplemented
        return self.cameras == other.cameras

    __hash__ = None  # type: ignore[assignment]

    def allclose(self, other: CameraRig, rtol: float = 1e-9, atol: float = 1e-9) -> bool:
        """Same cameras in the same order, numeric fields within tolerance."""
        return len(self) == len(other) and all(
            a.allclose(b, rtol=rtol, atol=atol) for a, b in zip(self, other, strict=True)
        )

    @property
    def names(self) -> tuple[str, ...]:
        """Camera names, in order."""
        return tuple(c.name for c in self.cameras)

    @property
    def R(self) -> NDArray[np.float64]:
        """Rotations (V, 3, 3), world -> camera."""
        return self._params["R"]

    @property
    def T(self) -> NDArray[np.float64]:
        """Translations (V, 3), mm."""
        return self._params["T"]

    @property
    def fc(self) -> NDArray[np.float64]:
        """Focal lengths (V, 2), pixels."""
        return self._params["fc"]

    @property
    def cc(self) -> NDArray[np.float64]:
        """Principal points (V, 2), pixels."""
        return self._params["cc"]

    @property
    def alpha_c(self) -> NDArray[np.float64]:
        """Skews (V,)."""
        return self._params["alpha_c"]

    @property
    def kc(self) -> NDArray[np.float64]:
        """Distortion coefficients (V, 5), ``[k1, k2, p1, p2, k3]``."""
        return self._params["kc"]

    @property
    def sizes(self) -> NDArray[np.int64]:
        """Image sizes (V, 2) as ``[width, height]``, pixels."""
        return self._params["size"].astype(np.int64)

    @property
    def centers(self) -> NDArray[np.float64]:
        """Camera centres (V, 3) in world coordinates, mm."""
        return -np.einsum("vji,vj->vi", self.R, self.T)

    def scaled(self, width: int, height: int) -> CameraRig:
        """Every camera resized to ``width x height`` pixels (see :meth:`Camera.scaled`)."""
        return CameraRig(tuple(c.scaled(width, height) for c in self.cameras))

    # ------------------------------------------------------------------ projection
    def project_with_depth(
        self,
        points: ArrayLike,
        dtype: type[np.floating[Any]] | np.dtype[Any] = np.float64,
        method: Literal["numba", "numpy"] = "numba",
    ) -> tuple[FloatArray, FloatArray]:
        """Project world points into every camera at once.

        ``points``: (N, P, 3) world coordinates in mm (any leading batch shape ``...``, also
        none: (P, 3)). Returns ``uv`` (..., V, P, 2) pixels (integer-centre convention) and
        ``depth`` (..., V, P) camera-frame z in mm (``<= 0``: behind the camera, ``uv``
        meaningless). ``dtype=np.float32`` computes in single precision (faster, ~1e-4 px
        error at 640x480). ``method``: ``"numba"`` (default) runs a fused compiled kernel,
        ``"numpy"`` the vectorised reference (one (3V, 3) matrix product for all cameras, then
        the distortion elementwise); they agree to rounding error.
        """
        dt = np.dtype(dtype)
        if dt not in self._stacked:
            raise ValueError(f"CameraRig.project: dtype must be float64 or float32, got {dt}")
        pts = np.asarray(points, dtype=dt)
        if pts.ndim < 2 or pts.shape[-1] != 3:
            raise ValueError(
                "CameraRig.project: points must have shape (N, P, 3) or (P, 3) in mm, "
                f"got shape {pts.shape}"
            )
        V = len(self.cameras)
        lead, P = pts.shape[:-2], pts.shape[-2]
        if method == "numba":
            from mocap_gym.cameras._kernels import project_rig_kernel

            flat = np.ascontiguousarray(pts.reshape(-1, P, 3))
            uv = np.empty((flat.shape[0], V, P, 2), dtype=dt)
            depth = np.empty((flat.shape[0], V, P), dtype=dt)
            k = self._kernel_params[dt]
            project_rig_kernel(
                flat, k["R"], k["T"], k["fc"], k["cc"], k["alpha_c"], k["kc"], uv, depth
            )
            return uv.reshape(*lead, V, P, 2), depth.reshape(*lead, V, P)
        if method != "numpy":
            raise ValueError(
                f"CameraRig.project: method must be 'numba' or 'numpy', got {method!r}"
            )
        s = self._stacked[dt]
        # (3V, 3) @ (..., 3, P) -> (..., 3V, P) -> (..., 3, V, P): one product for all cameras.
        xyz = (s.M @ np.swapaxes(pts, -1, -2) + s.t).reshape(*lead, 3, V, P)
        xc, yc, zc = xyz[..., 0, :, :], xyz[..., 1, :, :], xyz[..., 2, :, :]
        u, v = distort_project(xc, yc, zc, s.fc, s.cc, s.alpha_c, s.kc)
        return np.stack([u, v], axis=-1), zc

    def project(
        self,
        points: ArrayLike,
        dtype: type[np.floating[Any]] | np.dtype[Any] = np.float64,
        method: Literal["numba", "numpy"] = "numba",
    ) -> FloatArray:
        """Pixel coordinates (..., V, P, 2) of world points (..., P, 3) mm in all V cameras.

        See :meth:`project_with_depth`, which also returns the depths.
        """
        return self.project_with_depth(points, dtype, method)[0]

    def in_image(
        self, uv: ArrayLike, depth: ArrayLike | None = None, margin: float = 0.0
    ) -> NDArray[np.bool_]:
        """Whether projected points (..., V, P, 2) fall inside their camera's image.

        Inside means ``-0.5 + margin <= u <= width - 0.5 - margin`` (and likewise ``v``), and
        ``depth > 0`` when ``depth`` (..., V, P) is given. Returns a bool array (..., V, P).
        """
        uv = np.asarray(uv)
        size = self._params["size"][:, None, :]  # (V, 1, 2)
        ok = np.all((uv >= -0.5 + margin) & (uv <= size - 0.5 - margin), axis=-1)
        if depth is not None:
            ok &= np.asarray(depth) > 0
        return ok

    # ------------------------------------------------------------------ file format
    def to_dict(self) -> dict[str, Any]:
        """The rig as a JSON-ready dict in the FORMAT of this module's docstring."""
        return {
            "format": RIG_FORMAT,
            "version": RIG_VERSION,
            "units": "mm",
            "cameras": [
                {
                    "name": c.name,
                    "width": c.width,
                    "height": c.height,
                    "fc": c.fc.tolist(),
                    "cc": c.cc.tolist(),
                    "alpha_c": c.alpha_c,
                    "kc": c.kc.tolist(),
                    "R": c.R.tolist(),
                    "T": c.T.tolist(),
                }
                for c in self.cameras
            ],
        }

    def to_json(self) -> str:
        """The rig file's text (see FORMAT), newline-terminated; one line per camera field."""
        d = self.to_dict()
        head = ",\n".join(
            f"  {json.dumps(k)}: {json.dumps(d[k])}" for k in ("format", "version", "units")
        )
        cams = ",\n".join(
            "    {\n"
            + ",\n".join(f"      {json.dumps(k)}: {json.dumps(v)}" for k, v in c.items())
            + "\n    }"
            for c in d["cameras"]
        )
        return "{\n" + head + ',\n  "cameras": [\n' + cams + "\n  ]\n}\n"

    def save(self, path: str | os.PathLike[str]) -> None:
        """Write the rig to ``path`` as JSON (see FORMAT)."""
        Path(path).write_text(self.to_json(), encoding="utf-8")

    @classmethod
    def from_dict(cls, data: Any, source: str = "<dict>") -> CameraRig:
        """Build a rig from a parsed rig file; ``source`` names it in error messages."""
        if not isinstance(data, dict):
            raise ValueError(
                f"{source}: a rig file must hold a JSON object, got {type(data).__name__}"
            )
        for key, expected in (("format", RIG_FORMAT), ("version", RIG_VERSION), ("units", "mm")):
            if key not in data:
                raise ValueError(
                    f"{source}: missing top-level field {key!r} (expected {expected!r})"
                )
            if data[key] != expected or type(data[key]) is not type(expected):
                raise ValueError(f"{source}: field {key!r} must be {expected!r}, got {data[key]!r}")
        extra = set(data) - {"format", "version", "units", "cameras"}
        if extra:
            raise ValueError(f"{source}: unknown top-level fields {sorted(extra)}")
        cams_data = data.get("cameras")
        if not isinstance(cams_data, list) or not cams_data:
            raise ValueError(
                f"{source}: field 'cameras' must be a non-empty list, got {cams_data!r}"
            )
        cameras = []
        for i, rec in enumerate(cams_data):
            label = f"camera {i}"
            if isinstance(rec, dict) and isinstance(rec.get("name"), str):
                label += f" ({rec['name']!r})"
            if not isinstance(rec, dict):
                raise ValueError(
                    f"{source}: {label} must be a JSON object, got {type(rec).__name__}"
                )
            missing = [k for k in CAMERA_FIELDS if k not in rec]
            if missing:
                raise ValueError(f"{source}: {label}: missing field(s) {missing}")
            unknown = sorted(set(rec) - set(CAMERA_FIELDS))
            if unknown:
                raise ValueError(
                    f"{source}: {label}: unknown field(s) {unknown}; expected {list(CAMERA_FIELDS)}"
                )
            for k in ("width", "height"):
                if isinstance(rec[k], bool) or not isinstance(rec[k], int):
                    raise ValueError(
                        f"{source}: {label}: field {k!r} must be an integer, got {rec[k]!r}"
                    )
            try:
                cameras.append(Camera(**{k: rec[k] for k in CAMERA_FIELDS}))
            except ValueError as exc:
                raise ValueError(f"{source}: {label}: {exc}") from exc
        try:
            return cls(tuple(cameras))
        except ValueError as exc:
            raise ValueError(f"{source}: {exc}") from exc

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> CameraRig:
        """Read a rig file (see FORMAT); ValueError naming the file, camera and field if malformed."""
        p = Path(path)
        return cls.from_dict(read_json_strict(p), source=str(p))

    @classmethod
    def from_cameras(cls, cameras: Sequence[Camera]) -> CameraRig:
        """``CameraRig(tuple(cameras))``."""
        return cls(tuple(cameras))
