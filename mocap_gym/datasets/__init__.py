"""Sequences to track, whatever their source.

* :mod:`~mocap_gym.datasets.sequence`: the :class:`Sequence` interface (rig, masks, ground truth);
* :mod:`~mocap_gym.datasets.motion`: BVH / ASF-AMC readers, retargeting onto our skeleton,
  resampling, procedural walking, gesturing and boxing;
* :mod:`~mocap_gym.datasets.scene`, :mod:`~mocap_gym.datasets.recording`,
  :mod:`~mocap_gym.datasets.background`: synthetic multi-view recordings and the per-pixel
  colour background model that turns them into foreground masks;
* :mod:`~mocap_gym.datasets.suites`: the ``builtin`` and ``cmu`` suites (S1–S3 × walking,
  gesturing, boxing; small and full), generated on demand and cached;
* :mod:`~mocap_gym.datasets.format`: the on-disk format (``docs/format.md``);
* :mod:`~mocap_gym.datasets.humaneva`: the HumanEva-I loader; :mod:`~mocap_gym.datasets.c3d`:
  C3D points read and written through the ``c3d`` package;
* :mod:`~mocap_gym.datasets.cli`: ``python -m mocap_gym.data generate | info | show``.
"""
