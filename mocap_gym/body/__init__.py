"""The human body model: units mm and rad, world Z up.

* :mod:`~mocap_gym.body.skeleton`: the 16-joint kinematic tree, full poses (51,) and forward
  kinematics;
* :mod:`~mocap_gym.body.layouts`: the 28-, 39- and 51-DOF layouts that map a search vector to a
  full pose;
* :mod:`~mocap_gym.body.mesh`: the subjects' bodies (shape, skinned mesh, the 16 part hulls,
  markers), from the shipped asset ``assets/hm08.npz`` (rebuilt by
  :mod:`~mocap_gym.body.build_asset`).
"""
