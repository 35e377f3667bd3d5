"""Sequences to track, whatever their source.

* :mod:`~mocap_gym.datasets.sequence`: the :class:`Sequence` interface (rig, masks, ground truth);
* :mod:`~mocap_gym.datasets.motion`: BVH / ASF-AMC readers, retargeting onto our skeleton,
  resampling, procedural walking, gesturing and boxing;
* :mod:`~mocap_gym.datasets.synthetic`: synthetic multi-view recordings (scene, recording) and
  the per-pixel colour background model that turns them into foreground masks;
* :mod:`~mocap_gym.datasets.formats`: the on-disk format (``docs/format.md``), the HumanEva-I
  loader, C3D points read and written through the ``c3d`` package, video and image-folder
  frames;
* :mod:`~mocap_gym.datasets.suites`: the built-in and ``cmu`` suites (S1–S3 × walking,
  gesturing, boxing; small and full), generated on demand and cached;
* :mod:`~mocap_gym.datasets.resolver`: one resolver from a name (suite, ``suite/sequence``,
  registered name, ``module:function``) to a Sequence, used by the bench and the CLIs;
* :mod:`~mocap_gym.datasets.cli`: ``python -m mocap_gym.data generate | info | show``.
"""
