"""The simulated patient's ball shoulder: its angles in the arm model, torques on its coordinates,
the soft range-of-motion stop (a reduced-ROM patient), the rest posture."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from rehablfd.errors import ParameterError
from rehablfd.patients.arm_model import CHART_ANGLES, arm_angles_from_joints, humerus_rotation
from rehablfd.patients.rom import RangeOfMotion
from rehablfd.sim import joint_angles as ja
from rehablfd.sim._mujoco import mujoco
from rehablfd.sim.behaviours import Spasm
from rehablfd.sim.patient import SHOULDER_COORDINATES, PatientSpec
from rehablfd.sim.posing import pose_arm
from rehablfd.sim.scene import SimConfig
from rehablfd.sim.shoulder import elevation_limit_deg, matrix_quaternion
from rehablfd.sim.world import SimWorld

pytestmark = pytest.mark.sim

#: the ball's angles against the arm model's of the simulator's joint centres (brief: < 0.5°)
ARM_MODEL_ATOL_DEG = 0.5
#: the quaternion's angles against the angles it was made from (round trip, float noise)
ROUND_TRIP_ATOL_DEG = 1e-6
#: a coordinate's rate from its gradient against its change over one small integration step
RATE_RTOL = 1e-3
#: how far the soft stop lets a 50 N push carry the arm past a 90° flexion limit [deg]
ROM_GIVE_DEG = 5.0


def _wrap(a: float) -> float:
    return (a + 180.0) % 360.0 - 180.0


@pytest.fixture(scope="module", params=["right", "left"])
def arm_world(request: pytest.FixtureRequest) -> SimWorld:
    return SimWorld(PatientSpec(arm=request.param), SimConfig(visual_meshes=False))


@settings(max_examples=60, deadline=None)
@given(
    plane=st.floats(-170.0, 170.0),
    elevation=st.floats(12.0, 165.0),
    axial=st.floats(-80.0, 80.0),
    elbow=st.floats(25.0, 140.0),
)
def test_the_balls_angles_are_the_arm_models(
    arm_world: SimWorld, plane: float, elevation: float, axial: float, elbow: float
) -> None:
    # on a threshold of "undefined" the two sides may fall either way by float noise
    assume(
        all(abs(elevation - edge) > 1e-6 for edge in (45.0, 135.0, 10.0, 170.0))
        and abs(elbow - 20.0) > 1e-6
    )
    w = arm_world
    pose_arm(w.model, w.data, w.patient, plane, elevation, axial, {"elbow_flexion": elbow})
    got = w.patient_joint_angles()
    to_body = np.linalg.inv(w.T_world_body)
    pts = [
        to_body[:3, :3] @ w.data.site(n).xpos + to_body[:3, 3]
        for n in ("patient/shoulder", "patient/elbow", "patient/wrist")
    ]
    ref = arm_angles_from_joints(*(p[None] for p in pts), w.patient.arm).as_dict()
    for name in CHART_ANGLES:
        expected = float(ref[name][0])
        if math.isnan(expected):
            assert math.isnan(got[name]), name
        else:
            assert abs(_wrap(got[name] - expected)) < ARM_MODEL_ATOL_DEG, (
                name,
                got[name],
                expected,
            )
    c = ja.shoulder_coordinates(w.patient_shoulder_quaternion(), w.patient.side)
    for name, value in (
        ("plane_of_elevation", plane),
        ("elevation", elevation),
        ("axial_rotation", axial),
    ):
        assert abs(_wrap(math.degrees(c[name]) - value)) < ROUND_TRIP_ATOL_DEG, name


def test_forward_flexion_past_ninety_and_a_horizontal_sweep_read_without_a_jump(
    world: SimWorld,
) -> None:
    """Where the hinge chain locked (flexion 90°), the ball's angles stay continuous and defined."""
    flexion = [
        ja.chart_angles_deg(matrix_quaternion(humerus_rotation(90.0, e, 0.0), 1.0), 1.0, 20.0)
        for e in np.arange(5.0, 150.0, 1.0)
    ]
    elev = np.array([a["elevation"] for a in flexion])
    assert np.all(np.abs(np.diff(elev) - 1.0) < 1e-6)
    sweep = [
        ja.shoulder_coordinates(matrix_quaternion(humerus_rotation(p, 90.0, 10.0), 1.0), 1.0)
        for p in np.arange(40.0, 140.0, 1.0)
    ]
    axial = np.degrees([s["axial_rotation"] for s in sweep])
    assert (
        np.max(np.abs(axial - 10.0)) < ROUND_TRIP_ATOL_DEG
    )  # the hinge chain's rotation swung 54° here


@settings(max_examples=30, deadline=None)
@given(
    plane=st.floats(-150.0, 150.0),
    elevation=st.floats(15.0, 160.0),
    axial=st.floats(-60.0, 60.0),
    omega=st.lists(st.floats(-1.0, 1.0), min_size=3, max_size=3),
    name=st.sampled_from(
        SHOULDER_COORDINATES + ("plane_of_elevation", "elevation", "axial_rotation")
    ),
)
def test_a_coordinates_gradient_gives_its_rate(
    plane: float, elevation: float, axial: float, omega: list[float], name: str
) -> None:
    """g · ω against the change over a step of MuJoCo's own ball integration (child-frame ω)."""
    for side in (1.0, -1.0):
        q = matrix_quaternion(humerus_rotation(plane, elevation, axial), side)
        g = ja.coordinate_gradient(name, q.tolist(), side)
        dt = 1e-6
        q1 = q.copy()
        mujoco.mju_quatIntegrate(q1, np.asarray(omega, dtype=float), dt)
        change = (
            math.remainder(
                ja.shoulder_coordinates(q1, side)[name] - ja.shoulder_coordinates(q, side)[name],
                math.tau,
            )
            / dt
        )
        assert change == pytest.approx(float(np.dot(g, omega)), rel=RATE_RTOL, abs=1e-4), (
            name,
            side,
        )


def _free_arm(world: SimWorld) -> None:
    """The hand out of the handle (the grip weld off): the patient's own arm alone."""
    world.data.eq_active[world.model.equality("grip").id] = 0
    world.data.qvel[:] = 0.0


def _hold(world: SimWorld, seconds: float) -> None:
    for _ in range(round(seconds / 0.002)):
        world.step_period()


def test_a_spasm_of_a_shoulder_coordinate_moves_the_arm_that_way() -> None:
    w = SimWorld(PatientSpec(), SimConfig(visual_meshes=False))
    _free_arm(w)
    pose_arm(w.model, w.data, w.patient, 0.0, 20.0, 0.0, {"elbow_flexion": 30.0})
    before = w.patient_joint_angles()["shoulder_abduction"]
    w.set_behaviour(Spasm(t_start=0.0, torque=10.0, joint="shoulder_abduction", duration=10.0))
    _hold(w, 0.3)
    assert w.patient_joint_angles()["shoulder_abduction"] > before + 10.0


def test_a_reduced_flexion_range_stops_the_arm() -> None:
    """A 50 N upward push on the free hand of an arm flexed 70°: a patient limited to 90° of
    forward flexion stays within ROM_GIVE_DEG of the limit in whatever plane the arm drifts to (the
    limit is interpolated between the planes, 90° forward, 180° sideways), a normal patient's arm
    goes on past 100° (the control case)."""

    def push(rom: RangeOfMotion) -> tuple[float, float]:
        w = SimWorld(PatientSpec(rom=rom), SimConfig(visual_meshes=False))
        _free_arm(w)
        pose_arm(w.model, w.data, w.patient, 90.0, 70.0, 0.0, {"elbow_flexion": 10.0})
        w.set_external_hand_force(np.array([0.0, 0.0, 50.0]))
        peak, excess = 0.0, -math.inf
        for _ in range(10):
            _hold(w, 0.1)
            a = w.patient_joint_angles()
            peak = max(peak, a["elevation"])
            excess = max(excess, a["elevation"] - elevation_limit_deg(rom, a["plane_of_elevation"]))
        return peak, excess

    peak, excess = push(RangeOfMotion().with_limits(forward_flexion=90.0))
    assert -ROM_GIVE_DEG < excess < ROM_GIVE_DEG, excess
    free_peak, _ = push(RangeOfMotion())
    assert free_peak > 100.0 and free_peak > peak + 5.0, (free_peak, peak)


def test_the_elevation_limit_follows_the_plane() -> None:
    rom = RangeOfMotion().with_limits(forward_flexion=90.0, abduction=120.0)
    assert elevation_limit_deg(rom, 90.0) == pytest.approx(90.0)
    assert elevation_limit_deg(rom, 0.0) == pytest.approx(120.0)
    assert elevation_limit_deg(rom, 45.0) == pytest.approx(105.0)
    planes = np.linspace(-180.0, 180.0, 37)
    np.testing.assert_allclose(
        [elevation_limit_deg(rom, p) for p in planes], rom.elevation_limit(planes), atol=1e-12
    )


def test_a_start_pose_past_the_patients_range_is_refused() -> None:
    """The wrist forward at shoulder height (flexion 90°) for a patient limited to 45° of flexion."""
    w = SimWorld(
        PatientSpec(rom=RangeOfMotion().with_limits(forward_flexion=45.0)),
        SimConfig(visual_meshes=False),
    )
    from rehablfd.geometry import quaternion as quat
    from rehablfd.patients.library import arm_frames

    _, wrists, frames = arm_frames(
        np.array([[90.0, 90.0, 0.0, 90.0, 0.0]]),
        w.patient.upper_arm.length,
        w.patient.forearm.length,
    )
    with pytest.raises(
        ParameterError,
        match="range of motion: shoulder elevation 9[0-9] deg in the plane of "
        r"elevation \d+ deg, beyond the patient's \d+ deg",
    ):
        w.reset(wrists[0], quat.from_matrix(frames[0]))
    w.reset(*w.default_start_pose())  # the default start (arm at the side) is inside it


def test_the_spring_rests_at_ten_degrees_of_abduction_and_pulls_back_with_k() -> None:
    """No torque at rest; 30° further out in the frontal plane (no twist) the swing spring gives
    −k · 30° about the trunk's −y (abduction's axis) and nothing else; a twist alone gives
    −k_axial ψ about the humerus."""
    from rehablfd.sim.shoulder import passive_torque, rest_quaternion

    spec = PatientSpec()
    k, k_axial = (
        spec.joint("shoulder_abduction").stiffness,
        spec.joint("shoulder_rotation").stiffness,
    )
    rest = rest_quaternion(10.0, 0.0, 0.0, 1.0).tolist()
    assert np.allclose(
        passive_torque(rest, [0, 0, 0], rest, 1.0, spec.rom, k, k_axial), 0.0, atol=1e-12
    )
    r = humerus_rotation(0.0, 40.0, 0.0)
    t_child = np.array(
        passive_torque(
            matrix_quaternion(r, 1.0).tolist(), [0, 0, 0], rest, 1.0, spec.rom, k, k_axial
        )
    )
    np.testing.assert_allclose(
        r @ t_child, [0.0, k * math.radians(30.0), 0.0], atol=1e-9
    )  # +y: back towards the body
    r = humerus_rotation(0.0, 10.0, 20.0)
    t_child = np.array(
        passive_torque(
            matrix_quaternion(r, 1.0).tolist(), [0, 0, 0], rest, 1.0, spec.rom, k, k_axial
        )
    )
    u = r @ np.array([0.0, 0.0, -1.0])
    np.testing.assert_allclose(r @ t_child, -k_axial * math.radians(20.0) * u, atol=1e-9)


def test_unequal_swing_stiffnesses_are_refused() -> None:
    with pytest.raises(ParameterError, match="one swing stiffness"):
        PatientSpec().with_joint("shoulder_flexion", stiffness=8.0)


@settings(max_examples=50, deadline=None)
@given(
    plane=st.floats(-170.0, 170.0),
    elevation=st.floats(1.0, 169.0),
    axial=st.floats(-170.0, 170.0),
    side=st.sampled_from([1.0, -1.0]),
)
def test_the_springs_written_out_axial_rotation_is_the_coordinates(
    plane: float, elevation: float, axial: float, side: float
) -> None:
    from rehablfd.sim.shoulder import _axial_rotation

    q = matrix_quaternion(humerus_rotation(plane, elevation, axial), side)
    r = ja.quat_rows(q.tolist())
    got = _axial_rotation((-r[0][2], -r[1][2], -r[2][2]), (r[0][1], r[1][1], r[2][1]), side)
    assert (
        abs(
            math.remainder(
                got - ja.shoulder_coordinates(q.tolist(), side)["axial_rotation"], math.tau
            )
        )
        < 1e-9
    )
