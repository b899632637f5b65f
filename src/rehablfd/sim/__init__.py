"""The MuJoCo world: a UR5e with a wrist handle and a seated, scripted patient (docs/simulation.md).

Modules: :mod:`~rehablfd.sim.patient` (anthropometrics, joints), :mod:`~rehablfd.sim.behaviours`
(what the patient does), :mod:`~rehablfd.sim.scene` (the MjSpec model),
:mod:`~rehablfd.sim.mjcf` (the scene builder it shares with the cameras' scenes, and the offscreen renderer), :mod:`~rehablfd.sim.world`
(stepping, reset, ground truth), :mod:`~rehablfd.sim.servo` (the speedL emulation, pure numpy),
:mod:`~rehablfd.sim.sensor` (the F/T reading), :mod:`~rehablfd.sim.ur5e_dh` (UR's DH kinematics),
:mod:`~rehablfd.sim.ik` (reset-time IK). The backend is :mod:`rehablfd.backends.mujoco_ur5e`.
Importing anything but ``patient``, ``behaviours``, ``servo``, ``sensor`` and ``ur5e_dh`` needs
MuJoCo (``pip install 'rehab-lfd[sim]'``).
"""
