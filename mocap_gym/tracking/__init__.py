"""Tracking a whole sequence, and what it is compared with.

* :mod:`~mocap_gym.tracking.tracker`: :func:`track` (a zoo optimizer, frame after frame, under
  a protocol) and its :class:`TrackResult`; :func:`hold_baseline` (never leave the start pose);
* :mod:`~mocap_gym.tracking.optimum`: the fitness's optimum near the truth
  (:func:`optimum_baseline`), the floor a tracker can reach;
* :mod:`~mocap_gym.tracking.export`: a track's poses written as BVH, CSV, TRC or C3D marker
  trajectories (and TRC read back).
"""
