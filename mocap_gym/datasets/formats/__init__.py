"""Sequences on disk and the files they come from.

* :mod:`~mocap_gym.datasets.formats.disk`: the project's own on-disk format (``docs/format.md``):
  :func:`~mocap_gym.datasets.formats.disk.load_sequence`, ``save_sequence``, ``info``;
* :mod:`~mocap_gym.datasets.formats.humaneva`, :mod:`~mocap_gym.datasets.formats.c3d`: the
  HumanEva-I loader and its C3D reader;
* :mod:`~mocap_gym.datasets.formats.video`: frames of a video file or an image folder.

Motion files (BVH, ASF/AMC) are read in :mod:`mocap_gym.datasets.motion`.
"""
