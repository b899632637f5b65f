"""Feasibility of a scaled path for a patient's arm, before any motion (rehablfd.patients.feasibility)."""

from __future__ import annotations

import numpy as np
import pytest

from rehablfd.geometry import quaternion as quat
from rehablfd.learning import synthetic
from rehablfd.patients.arm_model import swing_reference, upper_arm_direction
from rehablfd.patients.feasibility import InfeasiblePathError, PatientArm, assess, check_path
from rehablfd.patients.rom import RangeOfMotion

UPPER, FORE = 0.31, 0.25


def _phases(n: int) -> np.ndarray:
    return np.exp(-np.linspace(0.0, 4.0, n))


def _wrist_poses(
    planes_deg, elevations_deg, elbow_deg: float, upper: float = UPPER, fore: float = FORE
):
    """Wrist positions (n, 3) and orientations (n, 4) of an arm with the given upper-arm chart angles,
    the elbow flexed ``elbow_deg`` in the neutral rotation; the wrist frame's x along the forearm."""
    pos, qs = [], []
    for p, t in zip(planes_deg, elevations_deg):
        u = upper_arm_direction(p, t)
        r = swing_reference(u[None])[0]
        e = np.radians(elbow_deg)
        f = np.cos(e) * u + np.sin(e) * r
        y = np.cross(u, f) if elbow_deg > 1 else np.cross(u, r)
        y /= np.linalg.norm(y)
        pos.append(upper * u + fore * f)
        qs.append(quat.from_matrix(np.column_stack((f, y, np.cross(f, y)))))
    return np.array(pos), np.array(qs)


def _flexion_path(top_deg: float, n: int = 200):
    elev = top_deg * (1.0 - np.cos(np.linspace(0.0, np.pi, n))) / 2.0 + 5.0
    return _wrist_poses(np.full(n, 90.0), elev, 25.0)


@pytest.mark.parametrize("exercise", synthetic.EXERCISES)
def test_the_papers_synthetic_exercises_fit_a_normal_arm_of_the_same_proportions(
    exercise: str,
) -> None:
    demo = synthetic.demonstration(exercise, limb_length=0.61, n_samples=300)
    upper = synthetic.UPPER_ARM_FRACTION * 0.61
    arm = PatientArm(upper_arm_m=upper, forearm_m=0.61 - upper)
    f = assess(_phases(300), demo.positions, demo.quaternions, arm)
    assert f.ok, f.problems
    assert np.max(np.abs(f.segment_error_m)) < 1e-3  # [m]


def test_forward_flexion_past_90_is_feasible_for_a_normal_arm_and_has_no_nan() -> None:
    pos, q = _flexion_path(145.0)
    f = check_path(_phases(len(pos)), pos, q, PatientArm(UPPER, FORE))
    assert np.nanmax(f.angles.elevation) == pytest.approx(150.0, abs=0.1)
    assert np.all(np.isfinite(f.angles.elevation)) and np.all(np.isfinite(f.angles.axial_rotation))


def test_a_150_degree_flexion_is_refused_for_a_patient_limited_to_90_naming_phase_and_joint() -> (
    None
):
    pos, q = _flexion_path(145.0)
    patient = PatientArm(UPPER, FORE, rom=RangeOfMotion().with_limits(forward_flexion=90))
    with pytest.raises(InfeasiblePathError) as err:
        check_path(_phases(len(pos)), pos, q, patient)
    msg = str(err.value)
    assert "elevation in the plane of elevation 90°" in msg and "beyond the patient's 90°" in msg
    assert "\n" not in msg
    # where it first exceeds 95° (90 + the 5° tolerance): the raised cosine's share of the way there
    pct = float(msg.split(" % of the path")[0].rsplit(" ", 1)[-1])
    share = np.arccos(1.0 - 2.0 * (95.0 - 5.0) / 145.0) / np.pi
    prog = np.log(_phases(len(pos))[0] / _phases(len(pos))) / 4.0
    expected = 100.0 * prog[int(np.ceil(share * (len(pos) - 1)))]
    assert pct == pytest.approx(expected, abs=1.0)


def test_a_path_beyond_the_patients_reach_is_refused_by_how_much() -> None:
    pos, q = _wrist_poses(np.zeros(50), np.linspace(10.0, 90.0, 50), 0.0)
    with pytest.raises(InfeasiblePathError, match=r"beyond 101\.8 % by 1\.8 cm"):
        check_path(_phases(50), pos * 1.05, q, PatientArm(UPPER, FORE))


def test_a_path_from_other_proportions_puts_the_elbow_in_the_air() -> None:
    pos, q = _wrist_poses(
        np.full(50, 90.0), np.linspace(10.0, 80.0, 50), 90.0, upper=0.20, fore=0.36
    )
    f = assess(_phases(50), pos, q, PatientArm(0.31, 0.25))
    assert not f.ok and "elbow" in f.problems[0] and "upper arm" in f.problems[0]


def test_range_of_motion_rejects_nonsense_limits() -> None:
    from rehablfd.errors import ParameterError

    with pytest.raises(ParameterError, match="forward_flexion"):
        RangeOfMotion(forward_flexion_deg=-5.0)
    with pytest.raises(ParameterError, match="unknown range-of-motion limit flexon"):
        RangeOfMotion().with_limits(flexon=90)
