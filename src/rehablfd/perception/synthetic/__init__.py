"""Synthetic RGB-D demonstrations with exact ground truth (docs/perception_data.md).

A capsule humanoid (the default) or a human-looking MakeHuman body (``body="human"``, the
``anny`` model, perception/synthetic/human.py) rendered offscreen in MuJoCo (``MUJOCO_GL=egl``)
performs an exercise of the library in a plain room, filmed by a D435-like camera with realistic depth noise; the
recording is written as ``rgbd-folder/1`` or as a RealSense ``.db3``, with the ground truth beside it.

>>> from rehablfd.perception.synthetic import render_demonstration, load_ground_truth
>>> rec = render_demonstration("elbow_flexion", "/tmp/elbow", duration_s=2.0, fps=10.0)  # doctest: +SKIP
>>> gt = load_ground_truth(rec)  # doctest: +SKIP
"""

from rehablfd.perception.synthetic.depth_noise import DepthNoise
from rehablfd.perception.synthetic.generator import (
    BODIES,
    SCENARIOS,
    DemoConfig,
    Demonstration,
    render_demonstration,
)
from rehablfd.perception.synthetic.ground_truth import (
    ANGLE_NAMES,
    GroundTruth,
    ground_truth_path,
    joint_angles_deg,
    load_ground_truth,
)
from rehablfd.perception.synthetic.human import PHENOTYPES, Phenotype
from rehablfd.perception.synthetic.motions import EXERCISES
from rehablfd.perception.synthetic.scene import CameraConfig
from rehablfd.perception.synthetic.skeleton import KEYPOINTS, BodyShape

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
