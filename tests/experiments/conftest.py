"""Shared fixtures: a short elbow exercise (4 s, 50 deg) and its calibrated corridor."""

from __future__ import annotations

import os

import pytest

os.environ.setdefault("MUJOCO_GL", "egl")

from rehablfd.experiments.calibration import CalibrationConfig, calibrate
from rehablfd.experiments.common import EXERCISES

#: every test session runs at the demonstration's pace with the restoring stiffness
FAST = {"alpha": 1.0, "k_restore": 5.0}


@pytest.fixture(scope="session")
def elbow():
    return EXERCISES[0].exercise(0.61)


@pytest.fixture(scope="session")
def elbow_model(elbow):
    return calibrate(
        elbow, mode="passive", limb_length=0.61, config=CalibrationConfig(repetitions=2), **FAST
    )
