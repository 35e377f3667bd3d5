"""Reading videos frame by frame through OpenCV, shared by the disk format and HumanEva-I."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np


class VideoReader:
    """Lazy frame access to one video file through OpenCV (sequential reads without seeking).

    ``count``, ``width``, ``height`` as OpenCV reports them (an unreadable video is a
    ``ValueError`` naming the file); ``read(f)`` frame f, BGR ``(H, W, 3)`` uint8; picklable
    (the capture reopens on first use).
    """

    def __init__(self, path: Path) -> None:
        self.path = path
        if not path.is_file():
            raise ValueError(f"{path}: missing video")
        self._cap: cv2.VideoCapture | None = None
        self._next = 0  # index of the frame the open capture returns next
        cap = self._open()
        self.count = round(cap.get(cv2.CAP_PROP_FRAME_COUNT))
        self.width = round(cap.get(cv2.CAP_PROP_FRAME_WIDTH))
        self.height = round(cap.get(cv2.CAP_PROP_FRAME_HEIGHT))
        if self.count <= 0 or self.width <= 0 or self.height <= 0:
            raise ValueError(f"{path}: OpenCV reports no frames or no size (unreadable video)")

    def _open(self) -> cv2.VideoCapture:
        if self._cap is None:
            cap = cv2.VideoCapture(str(self.path))
            if not cap.isOpened():
                raise ValueError(
                    f"{self.path}: OpenCV cannot open this video (corrupt or no codec)"
                )
            self._cap, self._next = cap, 0
        return self._cap

    def read(self, f: int) -> np.ndarray:
        cap = self._open()
        if f != self._next:
            cap.set(cv2.CAP_PROP_POS_FRAMES, f)
        ok, img = cap.read()
        if not ok or img is None:
            self.close()
            raise ValueError(f"{self.path}: cannot decode frame {f} (truncated or corrupt video)")
        self._next = f + 1
        return img

    def frames(self, max_frames: int) -> np.ndarray:
        """Up to ``max_frames`` frames evenly spread over the video, read sequentially."""
        step = max(1, self.count // max(1, max_frames))
        cap = cv2.VideoCapture(str(self.path))
        out = []
        try:
            for i in range(self.count):
                ok, img = cap.read()
                if not ok:
                    break
                if i % step == 0 and len(out) < max_frames:
                    out.append(img)
        finally:
            cap.release()
        if len(out) < 2:
            raise ValueError(f"{self.path}: needs at least 2 decodable background frames")
        return np.stack(out)

    def close(self) -> None:
        if self._cap is not None:
            self._cap.release()
            self._cap = None

    def __getstate__(self) -> dict:
        return {**self.__dict__, "_cap": None, "_next": 0}
