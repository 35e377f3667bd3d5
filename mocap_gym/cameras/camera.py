"""One calibrated camera: Bouguet's pinhole model with lens distortion.

The model is Jean-Yves Bouguet's (Camera Calibration Toolbox for MATLAB, ``project_points2``),
which is also the model of HumanEva's ``.cal`` files and, without skew, OpenCV's 5-coefficient
model. For a world point ``X`` (mm, world frame, Z up)::

    Xc = R @ X + T                        # camera frame, mm (x right, y down, z forward)
    x, y = Xc[0] / Xc[2], Xc[1] / Xc[2]   # normalised image coordinates
    r2 = x**2 + y**2
    radial = 1 + k1*r2 + k2*r2**2 + k3*r2**3
    xd = x*radial + 2*p1*x*y + p2*(r2 + 2*x**2)
    yd = y*radial + p1*(r2 + 2*y**2) + 2*p2*x*y
    u = fc[0]*(xd + alpha_c*yd) + cc[0]
    v = fc[1]*yd + cc[1]

with ``kc = [k1, k2, p1, p2, k3]`` (Bouguet's order, identical to OpenCV's first five).

Pixel convention (Bouguet and OpenCV alike): pixel coordinates are 0-based and **pixel centres
lie at integer coordinates**: ``(0, 0)`` is the centre of the top-left pixel, ``u`` grows to the
right (columns), ``v`` grows downwards (rows); the image covers ``[-0.5, width - 0.5] x
[-0.5, height - 0.5]``. A pixel ``(row i, column j)`` of a mask is therefore hit by a projected
point when ``round(u) == j`` and ``round(v) == i``. Resizing an image by a factor ``s`` maps
``u`` to ``(u + 0.5)*s - 0.5`` (see :meth:`Camera.scaled`).

Depth is the camera-frame ``z`` (mm): points with depth ``<= 0`` are behind the camera and their
pixel coordinates are meaningless (they may be ``inf`` or ``nan``); callers must mask them.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from mocap_gym._values import real_array

__all__ = ["R_TOL", "Camera", "look_at"]

#: Tolerance on ``max |R R^T - I|`` and ``|det R - 1|`` accepted for a rotation matrix.
R_TOL = 1e-4

FloatArray = NDArray[np.floating[Any]]


def _as_array(
    value: ArrayLike, field: str, shape: tuple[int, ...], owner: str
) -> NDArray[np.float64]:
    """Convert ``value`` to a read-only float64 array of ``shape``; ValueError otherwise
    (booleans, strings, complex numbers and non-finite values are refused)."""
    arr = real_array(value, f"{owner}: field {field!r}", shape)
    arr.setflags(write=False)
    return arr


def _as_size(value: Any, field: str, owner: str) -> int:
    """A positive integer image size (pixels)."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer, float, np.floating)):
        raise ValueError(f"{owner}: field {field!r} must be a positive integer, got {value!r}")
    if not float(value).is_integer() or value <= 0:
        raise ValueError(f"{owner}: field {field!r} must be a positive integer, got {value!r}")
    return int(value)


def check_rotation(R: NDArray[np.float64], owner: str, tol: float = R_TOL) -> None:
    """Raise ValueError unless ``R`` (3, 3) is orthonormal with determinant +1 within ``tol``."""
    err = float(np.max(np.abs(R @ R.T - np.eye(3))))
    det = float(np.linalg.det(R))
    if err > tol or abs(det - 1.0) > tol:
        raise ValueError(
            f"{owner}: field 'R' must be a rotation matrix (orthonormal, det +1, tolerance {tol}); "
            f"got max|R R^T - I| = {err:.3g}, det = {det:.6g}"
        )


def distort_project(
    xc: FloatArray,
    yc: FloatArray,
    zc: FloatArray,
    fc: FloatArray,
    cc: FloatArray,
    alpha_c: FloatArray,
    kc: FloatArray,
) -> tuple[FloatArray, FloatArray]:
    """Bouguet's ``project_points2`` from camera-frame coordinates to pixels.

    ``xc, yc, zc``: camera-frame coordinates (mm), any broadcastable shape ``S``. Intrinsics must
    broadcast against ``S`` along their leading axes: ``fc, cc`` (..., 2), ``alpha_c`` (...),
    ``kc`` (..., 5), e.g. ``fc`` (V, 1, 2) for ``S = (N, V, P)``. Returns ``(u, v)`` of shape ``S``
    in pixels (integer-centre convention). Points with ``zc <= 0`` give meaningless values.
    """
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        x = xc / zc
        y = yc / zc
        r2 = x * x + y * y
        k1, k2, p1, p2, k3 = (kc[..., i] for i in range(5))
        radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3))
        xy2 = 2.0 * x * y
        xd = x * radial + p1 * xy2 + p2 * (r2 + 2.0 * x * x)
        yd = y * radial + p1 * (r2 + 2.0 * y * y) + p2 * xy2
        u = fc[..., 0] * (xd + alpha_c * yd) + cc[..., 0]
        v = fc[..., 1] * yd + cc[..., 1]
    return u, v


@dataclass(frozen=True, eq=False)
class Camera:
    """A calibrated camera (Bouguet / HumanEva model), immutable.

    Fields (array-likes are converted to read-only float64 arrays and validated):

    ============  =======  ===============================================================
    field         shape    meaning
    ============  =======  ===============================================================
    ``name``      str      identifier, e.g. ``"BW1"``
    ``width``     int      image width, pixels (> 0)
    ``height``    int      image height, pixels (> 0)
    ``fc``        (2,)     focal lengths ``[fx, fy]``, pixels (> 0)
    ``cc``        (2,)     principal point ``[cx, cy]``, pixels (integer-centre convention)
    ``alpha_c``   scalar   skew coefficient (Bouguet): ``u = fx*(xd + alpha_c*yd) + cx``
    ``kc``        (5,)     distortion ``[k1, k2, p1, p2, k3]`` (Bouguet = OpenCV order)
    ``R``         (3, 3)   world -> camera rotation, ``Xc = R @ X + T``
    ``T``         (3,)     world -> camera translation, mm
    ============  =======  ===============================================================

    Equality (``==``) compares every field exactly; :meth:`allclose` compares with a tolerance.
    See the module docstring for the projection equations and the pixel convention.
    """

    name: str
    width: int
    height: int
    fc: NDArray[np.float64]
    cc: NDArray[np.float64]
    alpha_c: float
    kc: NDArray[np.float64]
    R: NDArray[np.float64]
    T: NDArray[np.float64]

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name:
            raise ValueError(f"Camera: field 'name' must be a non-empty string, got {self.name!r}")
        owner = f"camera {self.name!r}"
        set_ = object.__setattr__
        set_(self, "width", _as_size(self.width, "width", owner))
        set_(self, "height", _as_size(self.height, "height", owner))
        fc = _as_array(self.fc, "fc", (2,), owner)
        if np.any(fc <= 0):
            raise ValueError(f"{owner}: field 'fc' must be positive (pixels), got {fc.tolist()}")
        set_(self, "fc", fc)
        set_(self, "cc", _as_array(self.cc, "cc", (2,), owner))
        set_(self, "alpha_c", float(_as_array(self.alpha_c, "alpha_c", (), owner)))
        set_(self, "kc", _as_array(self.kc, "kc", (5,), owner))
        R = _as_array(self.R, "R", (3, 3), owner)
        check_rotation(R, owner)
        set_(self, "R", R)
        set_(self, "T", _as_array(self.T, "T", (3,), owner))

    # ------------------------------------------------------------------ comparisons
    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Camera):
            return NotImplemented
        return (
            self.name == other.name
            and self.width == other.width
            and self.height == other.height
            and self.alpha_c == other.alpha_c
            and all(
                np.array_equal(getattr(self, f), getattr(other, f))
                for f in ("fc", "cc", "kc", "R", "T")
            )
        )

    __hash__ = None  # type: ignore[assignment]

    def allclose(self, other: Camera, rtol: float = 1e-9, atol: float = 1e-9) -> bool:
        """Same name and size, and every numeric field equal within ``rtol``/``atol``."""
        return (
            self.name == other.name
            and self.width == other.width
            and self.height == other.height
            and all(
                np.allclose(getattr(self, f), getattr(other, f), rtol=rtol, atol=atol)
                for f in ("fc", "cc", "alpha_c", "kc", "R", "T")
            )
        )

    # ------------------------------------------------------------------ derived quantities
    @property
    def K(self) -> NDArray[np.float64]:
        """Intrinsic matrix (3, 3), pixels: ``[[fx, fx*alpha_c, cx], [0, fy, cy], [0, 0, 1]]``."""
        fx, fy = self.fc
        cx, cy = self.cc
        return np.array([[fx, fx * self.alpha_c, cx], [0.0, fy, cy], [0.0, 0.0, 1.0]])

    @property
    def center(self) -> NDArray[np.float64]:
        """Camera centre in world coordinates (3,), mm: ``-R^T T``."""
        return -self.R.T @ self.T

    @property
    def size(self) -> tuple[int, int]:
        """``(width, height)`` in pixels."""
        return (self.width, self.height)

    def replace(self, **changes: Any) -> Camera:
        """A copy with some fields changed (validated again)."""
        fields = {
            "name": self.name, "width": self.width, "height": self.height, "fc": self.fc,
            "cc": self.cc, "alpha_c": self.alpha_c, "kc": self.kc, "R": self.R, "T": self.T,
        }  # fmt: skip
        unknown = set(changes) - set(fields)
        if unknown:
            raise ValueError(
                f"Camera.replace: unknown fields {sorted(unknown)}; known: {list(fields)}"
            )
        fields.update(changes)
        return Camera(**fields)

    def scaled(self, width: int, height: int) -> Camera:
        """The same camera for the image resized to ``width x height`` pixels.

        With ``s = width / self.width`` (and ``t`` likewise for the height), the integer-centre
        convention maps ``u -> (u + 0.5)*s - 0.5``, so ``fc' = fc*s`` and
        ``cc' = (cc + 0.5)*s - 0.5``; skew and distortion (defined on normalised coordinates)
        are unchanged. Projections through the result are exactly the rescaled projections.
        """
        width = _as_size(width, "width", f"camera {self.name!r}.scaled")
        height = _as_size(height, "height", f"camera {self.name!r}.scaled")
        s = np.array([width / self.width, height / self.height])
        return self.replace(
            width=width, height=height, fc=self.fc * s, cc=(self.cc + 0.5) * s - 0.5
        )

    # ------------------------------------------------------------------ projection
    def to_camera_frame(self, points: ArrayLike) -> NDArray[np.float64]:
        """World points (..., 3) mm -> camera-frame points (..., 3) mm (``R @ X + T``)."""
        pts = _check_points(points, "Camera.to_camera_frame")
        return pts @ self.R.T + self.T

    def project_with_depth(
        self, points: ArrayLike, dtype: type[np.floating[Any]] | np.dtype[Any] = np.float64
    ) -> tuple[FloatArray, FloatArray]:
        """Project world points into this camera.

        ``points``: (..., P, 3) world coordinates, mm (any leading batch shape, including none).
        Returns ``uv`` (..., P, 2) pixels (integer-centre convention) and ``depth`` (..., P), the
        camera-frame z in mm (``<= 0``: behind the camera, ``uv`` meaningless). ``dtype``
        (float64 or float32) sets the working and output precision.
        """
        pts = _check_points(points, "Camera.project", dtype)
        R = self.R.astype(dtype)
        T = self.T.astype(dtype)
        xc = pts @ R[0] + T[0]
        yc = pts @ R[1] + T[1]
        zc = pts @ R[2] + T[2]
        u, v = distort_project(
            xc, yc, zc, self.fc.astype(dtype), self.cc.astype(dtype),
            np.asarray(self.alpha_c, dtype=dtype), self.kc.astype(dtype),
        )  # fmt: skip
        return np.stack([u, v], axis=-1), zc

    def project(
        self, points: ArrayLike, dtype: type[np.floating[Any]] | np.dtype[Any] = np.float64
    ) -> FloatArray:
        """Pixel coordinates (..., P, 2) of world points (..., P, 3) mm; see :meth:`project_with_depth`."""
        return self.project_with_depth(points, dtype)[0]

    def normalized_from_pixels(self, uv: ArrayLike, iterations: int = 20) -> NDArray[np.float64]:
        """Undistorted normalised coordinates (..., 2) of pixels ``uv`` (..., 2).

        Inverts the distortion by Bouguet's fixed-point iteration (``comp_distortion_oulu``);
        accurate to well below a pixel for the mild distortion of real lenses.
        """
        uv = np.asarray(uv, dtype=np.float64)
        if uv.ndim < 1 or uv.shape[-1] != 2:
            raise ValueError(
                f"Camera.normalized_from_pixels: uv must have shape (..., 2), got {uv.shape}"
            )
        yd = (uv[..., 1] - self.cc[1]) / self.fc[1]
        xd = (uv[..., 0] - self.cc[0]) / self.fc[0] - self.alpha_c * yd
        k1, k2, p1, p2, k3 = self.kc
        x, y = xd.copy(), yd.copy()
        for _ in range(iterations):  # iterations, not a loop over points
            r2 = x * x + y * y
            radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3))
            dx = 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x)
            dy = p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y
            x = (xd - dx) / radial
            y = (yd - dy) / radial
        return np.stack([x, y], axis=-1)

    def rays(self, uv: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """World rays through pixels ``uv`` (..., 2): ``origin`` (3,) mm and unit ``directions`` (..., 3)."""
        xy = self.normalized_from_pixels(uv)
        d_cam = np.concatenate([xy, np.ones((*xy.shape[:-1], 1))], axis=-1)
        d = d_cam @ self.R  # R^T d for row vectors
        return self.center, d / np.linalg.norm(d, axis=-1, keepdims=True)

    # ------------------------------------------------------------------ constructors
    @classmethod
    def look_at(
        cls,
        eye: ArrayLike,
        target: ArrayLike,
        up: ArrayLike = (0.0, 0.0, 1.0),
        *,
        name: str,
        width: int,
        height: int,
        fc: ArrayLike,
        cc: ArrayLike | None = None,
        alpha_c: float = 0.0,
        kc: ArrayLike = (0.0, 0.0, 0.0, 0.0, 0.0),
    ) -> Camera:
        """A camera at ``eye`` (3,) mm looking at ``target`` (3,) mm, image ``v`` axis along -``up``.

        ``fc`` is a scalar or ``[fx, fy]`` in pixels; ``cc`` defaults to the image centre
        ``((width - 1)/2, (height - 1)/2)`` (integer-centre convention).
        """
        owner = f"Camera.look_at({name!r})"
        eye_ = _as_array(eye, "eye", (3,), owner)
        target_ = _as_array(target, "target", (3,), owner)
        up_ = _as_array(up, "up", (3,), owner)
        forward = target_ - eye_
        n = np.linalg.norm(forward)
        if n == 0:
            raise ValueError(f"{owner}: eye and target must differ, both are {eye_.tolist()}")
        z = forward / n
        x = np.cross(z, up_)
        nx = np.linalg.norm(x)
        if nx < 1e-9 * max(np.linalg.norm(up_), 1e-300):
            raise ValueError(
                f"{owner}: up {up_.tolist()} must not be parallel to the viewing direction"
            )
        x = x / nx
        y = np.cross(z, x)
        R = np.stack([x, y, z])
        fc_arr = np.broadcast_to(np.asarray(fc, dtype=np.float64), (2,))
        if cc is None:
            cc = ((width - 1) / 2.0, (height - 1) / 2.0)
        return cls(
            name=name, width=width, height=height, fc=fc_arr, cc=cc, alpha_c=alpha_c, kc=kc,
            R=R, T=-(R @ eye_),
        )  # fmt: skip

    @classmethod
    def from_opencv(
        cls,
        K: ArrayLike,
        dist: ArrayLike | None,
        R: ArrayLike,
        t: ArrayLike,
        width: int,
        height: int,
        name: str,
    ) -> Camera:
        """A camera from an OpenCV-style calibration.

        ``K`` (3, 3) pixels, upper triangular with ``K[2, 2] == 1``; skew ``K[0, 1]`` becomes
        ``alpha_c = K[0, 1] / K[0, 0]``. ``dist``: ``None`` or OpenCV coefficients of length 4
        ``(k1, k2, p1, p2)`` or 5 ``(+ k3)``; lengths 8, 12, 14 (rational, thin-prism, tilt
        models) are accepted only if every term past the fifth is zero. ``R``: rotation matrix
        (3, 3) or Rodrigues vector (3,) radians; ``t`` (3,) mm; world -> camera ``Xc = R X + t``.
        """
        import cv2

        owner = f"camera {name!r} (from_opencv)"
        K_ = _as_array(K, "K", (3, 3), owner)
        if K_[1, 0] != 0 or K_[2, 0] != 0 or K_[2, 1] != 0 or K_[2, 2] != 1:
            raise ValueError(
                f"{owner}: K must be [[fx, s, cx], [0, fy, cy], [0, 0, 1]], got {K_.tolist()}"
            )
        if K_[0, 0] <= 0:
            raise ValueError(f"{owner}: K[0, 0] (fx) must be positive, got {K_[0, 0]}")
        if dist is None:
            d = np.zeros(5)
        else:
            d = real_array(dist, f"{owner}: dist").ravel()
            if d.size == 4:
                d = np.append(d, 0.0)
            elif d.size in (8, 12, 14):
                if np.any(d[5:] != 0):
                    raise ValueError(
                        f"{owner}: dist has {d.size} coefficients with non-zero terms past k3 "
                        f"({d[5:].tolist()}); the Bouguet model supports only (k1, k2, p1, p2, k3). "
                        "Recalibrate without CALIB_RATIONAL_MODEL / THIN_PRISM / TILTED_MODEL."
                    )
                d = d[:5]
            elif d.size != 5:
                raise ValueError(
                    f"{owner}: dist must have 4, 5 (or 8/12/14 with zero extra terms) "
                    f"coefficients, got {d.size}"
                )
        R_in = real_array(R, f"{owner}: R")
        if R_in.shape == (3, 3):
            R_mat = R_in
        elif R_in.size == 3 and R_in.ndim <= 2:
            rvec = _as_array(R_in.ravel(), "rvec", (3,), owner)
            R_mat = cv2.Rodrigues(rvec.reshape(3, 1))[0]
        else:
            raise ValueError(
                f"{owner}: R must be a (3, 3) matrix or a (3,) rvec, got shape {R_in.shape}"
            )
        return cls(
            name=name, width=width, height=height, fc=(K_[0, 0], K_[1, 1]), cc=(K_[0, 2], K_[1, 2]),
            alpha_c=K_[0, 1] / K_[0, 0], kc=d, R=R_mat, T=real_array(t, f"{owner}: t").ravel(),
        )  # fmt: skip

    def to_opencv(
        self,
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        """``(K (3, 3), dist (5,), rvec (3,), tvec (3,) mm)`` for OpenCV.

        ``K[0, 1] = fx*alpha_c`` holds the skew. Beware: ``cv2.projectPoints`` ignores
        ``K[0, 1]``, so it matches this camera only when ``alpha_c == 0``.
        """
        import cv2

        rvec = cv2.Rodrigues(np.ascontiguousarray(self.R))[0].ravel()
        return self.K, self.kc.copy(), rvec, self.T.copy()


def look_at(
    eye: ArrayLike, target: ArrayLike, up: ArrayLike = (0.0, 0.0, 1.0), **kwargs: Any
) -> Camera:
    """Alias of :meth:`Camera.look_at`."""
    return Camera.look_at(eye, target, up, **kwargs)


def _check_points(
    points: ArrayLike, owner: str, dtype: type[np.floating[Any]] | np.dtype[Any] = np.float64
) -> FloatArray:
    """``points`` as an array (..., 3) of ``dtype``; ValueError on a wrong shape."""
    pts = np.asarray(points, dtype=dtype)
    if pts.ndim < 1 or pts.shape[-1] != 3:
        raise ValueError(
            f"{owner}: points must have shape (..., P, 3) in mm, got shape {pts.shape}"
        )
    return pts


def stack_cameras(cameras: Sequence[Camera]) -> dict[str, NDArray[np.float64]]:
    """Stack the parameters of V cameras: ``R`` (V, 3, 3), ``T`` (V, 3), ``fc``/``cc`` (V, 2),
    ``alpha_c`` (V,), ``kc`` (V, 5), ``size`` (V, 2) as ``[width, height]``."""
    return {
        "R": np.stack([c.R for c in cameras]),
        "T": np.stack([c.T for c in cameras]),
        "fc": np.stack([c.fc for c in cameras]),
        "cc": np.stack([c.cc for c in cameras]),
        "alpha_c": np.array([c.alpha_c for c in cameras]),
        "kc": np.stack([c.kc for c in cameras]),
        "size": np.array([[c.width, c.height] for c in cameras], dtype=np.float64),
    }
