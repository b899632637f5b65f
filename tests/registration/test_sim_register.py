"""Registration through the simulated wrist camera against the simulator's ground truth (issue 8's
goals in every exercise's start posture), and the rejection of bad views (no markers, two people,
not the whole upper body)."""

from __future__ import annotations

import numpy as np
import pytest

from rehablfd.errors import RehabError
from rehablfd.geometry import frames
from rehablfd.sim.cameras.wrist.calibration import look_at
from rehablfd.sim.cameras.wrist.register import (
    calibrate_sim_hand_eye,
    register_for_exercise,
    register_in_simulation,
    register_views,
    registration_errors,
    viewing_poses,
)

#: the one-posture registration (register_in_simulation) in SimWorld's default start posture (the
#: standard posture: elbow at 90°, forearm forward, thumb up), with a margin for other GL renderers
YAW_ATOL_DEG = 2.0
ORIGIN_ATOL_M = 0.017
GRASP_ATOL_M = 0.003
LIMB_ATOL_M = 0.010
#: issue 8's goals (the two-step registration of every exercise's start posture meets them)
GOAL_LIMB_M, GOAL_ORIGIN_M, GOAL_YAW_DEG, GOAL_GRASP_M = 0.01, 0.015, 2.0, 0.003

PATIENTS = [(0.50, -20.0), (0.55, -5.0), (0.58, 0.0), (0.61, 15.0)]
EXERCISE_NAMES = ("elbow_flexion", "shoulder_rotation", "shoulder_abduction")
_MIRROR = np.diag([-1.0, 1.0, 1.0])


def _world(limb: float, yaw: float, arm: str = "right"):  # type: ignore[no-untyped-def]
    from rehablfd.sim.patient import PatientSpec
    from rehablfd.sim.scene import SimConfig
    from rehablfd.sim.world import SimWorld

    w = SimWorld(
        PatientSpec(limb_length=limb, trunk_yaw_deg=yaw, arm=arm), SimConfig(visual_meshes=False)
    )  # type: ignore[arg-type]
    w.reset()
    return w


def synthetic_start(name: str, limb: float) -> tuple[np.ndarray, np.ndarray]:
    """(position, quaternion) in the body frame where ``rehab simulate`` / ``rehab experiments``
    start ``name``: the experiments' synthetic exercise, its path scaled to ``limb``."""
    from rehablfd.experiments.common import EXERCISES

    spec = next(e for e in EXERCISES if e.name == name)
    path = spec.exercise(0.61).dmp.reference_path(limb)
    st = path.sample(path.s_start)
    return np.asarray(st.position, float), np.asarray(st.quaternion, float)


def demo_start(name: str, limb: float) -> tuple[np.ndarray, np.ndarray]:
    """Where ``rehab demo``'s exercise starts: the rendered therapist's rest posture (the library's
    first key pose, :mod:`rehablfd.sim.bodies.motions`), scaled to ``limb``."""
    from rehablfd.geometry import quaternion as quat
    from rehablfd.sim.bodies.motions import exercise_angles
    from rehablfd.sim.bodies.skeleton import BodyShape, arm_points

    rest = exercise_angles(name, np.zeros(1), 1.0, 1)[0]
    a = arm_points(BodyShape.proportional(limb), rest, "right")
    return a.wrist - a.shoulder, quat.from_matrix(np.column_stack((a.hand_x, a.hand_y, a.hand_z)))


def mirrored(start: tuple[np.ndarray, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """A right arm's start pose for a left arm (x -> -x; the wrist frame stays right-handed)."""
    from rehablfd.geometry import quaternion as quat

    r = quat.to_matrix(start[1])
    return _MIRROR @ start[0], quat.from_matrix(_MIRROR @ r @ np.diag([1.0, 1.0, -1.0]))


def _two_step(limb: float, yaw: float, start: tuple[np.ndarray, np.ndarray], arm: str = "right"):  # type: ignore[no-untyped-def]
    w = _world(limb, yaw, arm)
    w.reset(*start)
    reg = register_for_exercise(w, *start)
    return reg, registration_errors(w, reg)


def _assert_goals(e: dict[str, float]) -> None:
    assert e["registration_limb_length_error_m"] <= GOAL_LIMB_M
    assert e["registration_origin_error_m"] <= GOAL_ORIGIN_M
    assert e["registration_yaw_error_deg"] <= GOAL_YAW_DEG
    assert e["grasp_point_error_m"] <= GOAL_GRASP_M


@pytest.fixture(scope="module")
def results() -> dict[tuple[float, float], dict[str, float]]:
    out = {}
    for limb, yaw in PATIENTS:
        w = _world(limb, yaw)
        out[(limb, yaw)] = registration_errors(w, register_in_simulation(w, seed=0))
    return out


@pytest.mark.slow
@pytest.mark.parametrize("patient", PATIENTS)
def test_registration_errors_per_patient(results, patient) -> None:  # type: ignore[no-untyped-def]
    e = results[patient]
    print(patient, {k: round(v, 4) for k, v in e.items()})
    assert e["registration_yaw_error_deg"] < YAW_ATOL_DEG
    assert e["registration_origin_error_m"] < ORIGIN_ATOL_M
    assert e["grasp_point_error_m"] < GRASP_ATOL_M
    assert e["registration_limb_length_error_m"] < LIMB_ATOL_M


#: patients off issue 8's four, among them the corners of the range that the keypoints missed
#: (0.50 m / +15° 15.3 mm, 0.61 m / -20° 10.7 mm); with the arm's depth geometry measured 1.0 / 1.2 /
#: 1.4 / 2.7 / 1.0 / 1.1 mm (docs/registration.md)
MORE_PATIENTS = [
    (0.52, 5.0),
    (0.56, -12.0),
    (0.59, -20.0),
    (0.57, 15.0),
    (0.50, 15.0),
    (0.61, -20.0),
]


@pytest.mark.slow
@pytest.mark.parametrize("patient", MORE_PATIENTS)
def test_limb_length_goal_for_more_patients(patient) -> None:  # type: ignore[no-untyped-def]
    w = _world(*patient)
    e = registration_errors(w, register_in_simulation(w, seed=0))
    assert e["registration_limb_length_error_m"] <= GOAL_LIMB_M


@pytest.mark.slow
@pytest.mark.parametrize("name", EXERCISE_NAMES)
def test_issue_goals_in_every_exercise_start(name: str) -> None:
    """Issue 8's goals for the four patients in the start posture of ``rehab simulate``'s exercise."""
    for limb, yaw in PATIENTS:
        reg, e = _two_step(limb, yaw, synthetic_start(name, limb))
        print(name, limb, yaw, {k: round(v, 4) for k, v in e.items()})
        _assert_goals(e)
        assert reg.n_views >= 3


@pytest.fixture(scope="module")
def demo_results() -> dict[str, dict[str, float]]:
    return {name: _two_step(0.53, 15.0, demo_start(name, 0.53))[1] for name in EXERCISE_NAMES}


@pytest.mark.slow
def test_demo_start_postures(demo_results) -> None:  # type: ignore[no-untyped-def]
    """The demo's patient (0.53 m, +15°) in the start posture of each of the demo's exercises: the
    body frame and the grasp meet the goals (the limb length: the next test)."""
    for name, e in demo_results.items():
        print(name, {k: round(v, 4) for k, v in e.items()})
        assert e["registration_origin_error_m"] <= GOAL_ORIGIN_M
        assert e["registration_yaw_error_deg"] <= GOAL_YAW_DEG
        assert e["grasp_point_error_m"] <= GOAL_GRASP_M


@pytest.mark.slow
def test_demo_patient_limb_length_goal(demo_results) -> None:  # type: ignore[no-untyped-def]
    """The demo's patient's limb length meets issue 8's goal (measured 2.7 mm with the arm's depth
    geometry; 11.3 mm with the keypoints)."""
    for e in demo_results.values():
        assert e["registration_limb_length_error_m"] <= GOAL_LIMB_M


@pytest.mark.slow
def test_left_arm_patient() -> None:
    w = _world(0.56, 8.0, "left")
    reg = register_in_simulation(w)
    e = registration_errors(w, reg)
    assert reg.arm == "left" and reg.n_views >= 3
    assert (
        e["registration_yaw_error_deg"] < YAW_ATOL_DEG
        and e["registration_origin_error_m"] < ORIGIN_ATOL_M
    )
    assert (
        e["grasp_point_error_m"] < GRASP_ATOL_M
        and e["registration_limb_length_error_m"] < LIMB_ATOL_M
    )
    for name in ("elbow_flexion", "shoulder_abduction"):  # the arm hanging: the band's markers
        reg, e = _two_step(0.56, 8.0, mirrored(synthetic_start(name, 0.56)), "left")
        print(name, {k: round(v, 4) for k, v in e.items()})
        assert reg.arm == "left"
        _assert_goals(e)


@pytest.fixture(scope="module")
def world():  # type: ignore[no-untyped-def]
    return _world(0.58, 0.0)


@pytest.fixture(scope="module")
def hand_eye(world):  # type: ignore[no-untyped-def]
    return calibrate_sim_hand_eye(world)


def test_view_without_markers_is_rejected(world, hand_eye) -> None:  # type: ignore[no-untyped-def]
    with pytest.raises(
        RehabError, match=r"view 0: the handle's markers \[7, 11, 1, 2, 3, 4\] are not in view"
    ):
        register_views(world, viewing_poses(world, 1, 0), hand_eye=hand_eye, markers=False)


def test_view_with_two_people_is_rejected(world, hand_eye) -> None:  # type: ignore[no-untyped-def]
    frontal = viewing_poses(world, 2, 0)[1:]  # the second person stands behind, on the other side
    with pytest.raises(RehabError, match="view 0: two people in view"):
        register_views(world, frontal, hand_eye=hand_eye, second_person=True)


def test_view_without_the_upper_body_is_rejected_and_others_kept(world, hand_eye) -> None:  # type: ignore[no-untyped-def]
    good = viewing_poses(world, 2, 0)
    wrist = frames.apply(np.asarray(world.T_world_base), world.tcp_pose_base()[0])
    close = look_at(wrist + np.array([0.05, 0.35, 0.25]), wrist)  # only the hand and the handle
    reg = register_views(world, [close, *good], hand_eye=hand_eye)
    assert reg.n_views == 2 or (reg.n_views == 1 and len(reg.rejected) == 2)
    assert reg.rejected[0].startswith("view 0: ")
    assert ("upper body is not in view" in reg.rejected[0]) or (
        "no person in view" in reg.rejected[0]
    )


def test_registration_file_round_trip(world, hand_eye, tmp_path) -> None:  # type: ignore[no-untyped-def]
    from rehablfd.session.files import load_registration, save_registration

    reg = register_views(world, viewing_poses(world, 1, 0), hand_eye=hand_eye)
    save_registration(tmp_path / "reg.json", reg.registration("p01"))
    back = load_registration(tmp_path / "reg.json", "p01")
    np.testing.assert_allclose(back.T_base_body, reg.T_base_body, atol=1e-12)
    assert back.limb_length_m == pytest.approx(reg.limb_length_m) and back.arm == "right"
