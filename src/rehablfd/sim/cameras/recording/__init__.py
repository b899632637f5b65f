"""Synthetic RGB-D demonstrations with exact ground truth (docs/perception_data.md).

A capsule humanoid (the default) or a human-looking MakeHuman body (``body="human"``, the
``anny`` model, sim/bodies/human.py) rendered offscreen in MuJoCo (``MUJOCO_GL=egl``)
performs an exercise of the library in a plain room, filmed by a D435-like camera with realistic depth noise; the
recording is written as ``rgbd-folder/1`` or as a RealSense ``.db3``, with the ground truth beside it.

>>> from rehablfd.sim.cameras.recording import render_demonstration, load_ground_truth
>>> rec = render_demonstration("elbow_flexion", "/tmp/elbow", duration_s=2.0, fps=10.0)  # doctest: +SKIP
>>> gt = load_ground_truth(rec)  # doctest: +SKIP
"""

from rehablfd.sim.bodies.human import PHENOTYPES, Phenotype
from rehablfd.sim.bodies.motions import EXERCISES
from rehablfd.sim.bodies.skeleton import KEYPOINTS, BodyShape
from rehablfd.sim.cameras.depth_noise import DepthNoise
from rehablfd.sim.cameras.recording.generator import (
    BODIES,
    SCENARIOS,
    DemoConfig,
    Demonstration,
    render_demonstration,
)
from rehablfd.sim.cameras.recording.ground_truth import (
    ANGLE_NAMES,
    GroundTruth,
    ground_truth_path,
    joint_angles_deg,
    load_ground_truth,
)
from rehablfd.sim.cameras.scene import CameraConfig

__all__ = [
    "ANGLE_NAMES",
    "BODIES",
    "EXERCISES",
    "KEYPOINTS",
    "PHENOTYPES",
    "SCENARIOS",
    "BodyShape",
    "CameraConfig",
    "DemoConfig",
    "Demonstration",
    "DepthNoise",
    "GroundTruth",
    "Phenotype",
    "ground_truth_path",
    "joint_angles_deg",
    "load_ground_truth",
    "render_demonstration",
]
