"""The on-disk sequence format: writer, lazy reader, summary. Specification: ``docs/format.md``.

A sequence is a folder::

    NAME/
      meta.json            written LAST; {"format": "mocap_gym.sequence", "version": 1, ...,
                           "complete": true}
      rig.json             the camera rig (mocap_gym.cameras.CameraRig JSON format)
      ground_truth.npz     markers (T, 15, 3) float64 mm (NaN = unknown), valid (T,) bool,
                           initial_pose (51,) float64, optional poses (T, 51) float64
      masks/{cam}/{t:06d}.png     (default) uint8 0/255, one per camera and frame
      masks/{cam}.mp4|.avi        or one video per camera (lossy: thresholded at 128 on read)
      images/{cam}/{t:06d}.png|.jpg   optional camera images (BGR as OpenCV writes them)
      images/{cam}.mp4|.avi           or one video per camera

:class:`SequenceWriter` writes into ``NAME.partial/`` and renames it to ``NAME`` only when it is
closed without an exception, after ``meta.json`` (with ``"complete": true``) is in place, so an
interrupted generation never leaves a folder that :func:`load_sequence` accepts.

:func:`load_sequence` returns a :class:`DiskSequence`: ground truth is loaded at once (a few
floats a frame), masks and images are decoded on demand, one frame at a time, and only the last
``cache_size`` frames are kept (memory independent of the sequence length).

Errors (missing or incomplete ``meta.json``, a version newer than this reader, a field of the
wrong type or value (``fps`` not a positive finite number, an ``image_size`` that is not two
positive integers, repeated camera names, a key repeated in one JSON object), a missing camera
folder or video, cameras with different frame counts, an unreadable PNG or video, malformed
ground truth (:func:`check_ground_truth`: not real numbers, inf, NaN in a frame marked valid,
``valid`` not bool)) raise ``ValueError`` naming the file and the problem.

The code lives in three modules, all re-exported here: ``disk_schema`` (constants, ``meta.json``
and ground-truth checks), ``disk_write`` (writing) and ``disk_read`` (reading).
"""

from mocap_gym.datasets.formats.disk_read import DiskSequence, info, load_sequence
from mocap_gym.datasets.formats.disk_schema import (
    FORMAT,
    IMAGE_STORAGES,
    MASK_STORAGES,
    VERSION,
    check_ground_truth,
)
from mocap_gym.datasets.formats.disk_write import SequenceWriter, save_sequence

__all__ = [
    "FORMAT",
    "IMAGE_STORAGES",
    "MASK_STORAGES",
    "VERSION",
    "DiskSequence",
    "SequenceWriter",
    "check_ground_truth",
    "info",
    "load_sequence",
    "save_sequence",
]
