"""Synthetic multi-view recordings.

* :mod:`~mocap_gym.datasets.synthetic.scene`: the lab scene (room, props, lights) and its GL
  renderer;
* :mod:`~mocap_gym.datasets.synthetic.recording`: a motion + subject + rig → a recorded sequence
  (images, ground truth, masks);
* :mod:`~mocap_gym.datasets.synthetic.background`: the per-pixel colour background model that
  turns images into foreground masks.
"""
