"""The exercise library (rehablfd.patients.library): inside normal ROM, read back by the arm model."""

from __future__ import annotations

import numpy as np
import pytest

from rehablfd.errors import ParameterError
from rehablfd.patients import library
from rehablfd.patients.arm_model import arm_angles_from_joints
from rehablfd.patients.feasibility import PatientArm, check_path
from rehablfd.patients.rom import RangeOfMotion, rom_violations

#: the arm model reads its own poses back [deg]
READBACK_DEG = 1e-6


def test_the_library_has_the_papers_three_and_at_least_ten() -> None:
    assert {"elbow_flexion", "shoulder_rotation", "shoulder_abduction"} <= set(library.NAMES)
    assert len(library.NAMES) >= 10
    with pytest.raises(
        ParameterError, match="unknown exercise 'jumping_jack'; expected one of elbow_flexion"
    ):
        library.exercise("jumping_jack")


@pytest.mark.parametrize("name", library.NAMES)
def test_every_exercise_is_inside_normal_adult_rom_and_reads_back(name: str) -> None:
    ex = library.exercise(name)
    t = np.linspace(0.0, 6.0, 301)
    poses = ex.poses(t, 6.0, 2)
    assert np.allclose(poses[0], poses[-1], atol=1e-6) and np.allclose(
        poses[0], ex.keyposes[0].as_array()
    )
    assert np.max(np.abs(np.diff(poses, axis=0))) < 5.0  # [deg] per 20 ms: no jumps
    elbow, wrist, _ = library.arm_frames(poses, 0.30, 0.25)
    a = arm_angles_from_joints(np.zeros_like(elbow), elbow, wrist)
    assert not rom_violations(a, RangeOfMotion()), rom_violations(a, RangeOfMotion())[:1]
    assert np.allclose(a.elevation, poses[:, 1], atol=READBACK_DEG)
    assert np.allclose(a.elbow_flexion, poses[:, 3], atol=READBACK_DEG)
    defined = np.isfinite(a.axial_rotation)
    assert np.allclose(a.axial_rotation[defined], poses[defined, 2], atol=READBACK_DEG)


@pytest.mark.parametrize("name", library.NAMES)
def test_every_wrist_path_is_feasible_for_the_arm_it_was_made_for(name: str) -> None:
    times, pos, q = library.wrist_path(name, 0.57, duration_s=4.0, fps=50.0)
    assert np.allclose(np.linalg.norm(q, axis=1), 1.0, atol=1e-9)
    assert np.max(np.linalg.norm(pos, axis=1)) <= 0.57 + 1e-9
    phases = np.exp(-3.0 * times / times[-1])
    check_path(phases, pos, q, PatientArm(0.545 * 0.57, 0.455 * 0.57))
