"""Simulated cameras: rendered RGB-D of the MuJoCo scene with D435-like depth noise.

``scene`` (the renderer and camera), ``depth_noise``, ``recording`` (the therapist's demonstration
with exact ground truth, ``python -m rehablfd.sim.cameras.recording``) and ``wrist`` (the
robot's wrist camera viewing the patient, for registration).
"""
