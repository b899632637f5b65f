"""PatientSpec: validation, anthropometric proportions, and the joint sign conventions (each hinge
and the ball shoulder's coordinates move the limb in the anatomical positive direction, checked
against the perception module's geometric joint-angle definitions)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rehablfd.errors import ParameterError
from rehablfd.sim.patient import HINGE_NAMES, PatientSpec
from rehablfd.sim.posing import pose_arm
from rehablfd.sim.scene import SimConfig
from rehablfd.sim.world import SimWorld

pytestmark = pytest.mark.sim

ANGLE_ATOL_DEG = 0.05  # hinge angle vs the geometric definition for single-joint motions
LENGTH_RTOL = 1e-12


def test_segments_follow_winter_proportions() -> None:
    p = PatientSpec(limb_length=0.60, body_mass=80.0)
    assert p.upper_arm.length + p.forearm.length == pytest.approx(0.60, rel=LENGTH_RTOL)
    assert p.upper_arm.length / 0.60 == pytest.approx(0.186 / 0.332)
    assert p.upper_arm.mass == pytest.approx(0.028 * 80.0)
    assert p.forearm.mass == pytest.approx(0.016 * 80.0)
    assert p.hand.mass == pytest.approx(0.006 * 80.0)
    assert p.forearm.com == pytest.approx(0.430 * p.forearm.length)
    assert p.height == pytest.approx(0.60 / 0.332)


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("limb_length", 0.2),
        ("limb_length", float("nan")),
        ("arm", "both"),
        ("body_mass", 10.0),
        ("trunk_position", (0.0, 0.0)),
        ("trunk_yaw_deg", 120.0),
        ("trunk_lean_deg", 60.0),
        ("trunk_side_lean_deg", -40.0),
    ],
)
def test_validation_names_the_field(field: str, value: object) -> None:
    with pytest.raises(ParameterError, match=field):
        PatientSpec(**{field: value})  # type: ignore[arg-type]


def test_joint_overrides() -> None:
    p = PatientSpec().with_joint("elbow_flexion", stiffness=8.0, rom_deg=(0.0, 120.0))
    assert p.joint("elbow_flexion").stiffness == 8.0
    assert p.joint("shoulder_flexion") == PatientSpec().joint("shoulder_flexion")
    with pytest.raises(ParameterError, match="rest_deg"):
        PatientSpec().with_joint("elbow_flexion", rom_deg=(30.0, 120.0))  # rest 20° outside
    with pytest.raises(ParameterError, match="unknown"):
        PatientSpec().joint("knee")


def _pose(world: SimWorld, angles_deg: dict[str, float]) -> dict[str, float]:
    """The arm posed by the old chain's angles: abduction in the frontal plane, flexion in the
    sagittal plane (one of the two at a time), rotation about the hanging humerus, hinges."""
    abd, flex = angles_deg.get("shoulder_abduction", 0.0), angles_deg.get("shoulder_flexion", 0.0)
    assert abd == 0.0 or flex == 0.0
    plane, elevation = (90.0, flex) if flex else (0.0, abd)
    hinges = {k: v for k, v in angles_deg.items() if k in HINGE_NAMES}
    pose_arm(
        world.model,
        world.data,
        world.patient,
        plane,
        elevation,
        angles_deg.get("shoulder_rotation", 0.0),
        hinges,
    )
    return world.patient_joint_angles()


@pytest.fixture(scope="module", params=["right", "left"])
def any_arm_world(request: pytest.FixtureRequest) -> SimWorld:
    return SimWorld(PatientSpec(arm=request.param), SimConfig(visual_meshes=False))


@settings(max_examples=25, deadline=None)
@given(angle=st.floats(5.0, 85.0))
def test_single_joint_motions_read_as_that_anatomical_angle(
    any_arm_world: SimWorld, angle: float
) -> None:
    w = any_arm_world
    for joint in ("shoulder_abduction", "shoulder_flexion", "elbow_flexion"):
        got = _pose(w, {joint: angle})
        assert got[joint] == pytest.approx(angle, abs=ANGLE_ATOL_DEG), joint
    # rotation and pronation need a bent elbow for their geometric reference
    got = _pose(w, {"elbow_flexion": 90.0, "shoulder_rotation": angle})
    assert got["shoulder_rotation"] == pytest.approx(angle, abs=ANGLE_ATOL_DEG)
    got = _pose(w, {"elbow_flexion": 90.0, "forearm_pronation": angle})
    assert got["forearm_pronation"] == pytest.approx(angle, abs=ANGLE_ATOL_DEG)


def test_anatomical_directions_right_arm() -> None:
    w = SimWorld(PatientSpec(arm="right"), SimConfig(visual_meshes=False))

    def elbow_body(angles: dict[str, float]) -> np.ndarray:
        _pose(w, angles)
        from rehablfd.geometry import frames

        return frames.apply(frames.invert(w.T_world_body), w.data.site("patient/elbow").xpos)

    assert elbow_body({"shoulder_abduction": 30.0})[0] > 0.05, "abduction moves the right arm to +x"
    assert elbow_body({"shoulder_flexion": 30.0})[1] > 0.05, "flexion moves the arm forward"
    _pose(w, {"elbow_flexion": 90.0, "shoulder_rotation": 30.0})
    assert w.wrist_position_body()[0] > 0.05, "external rotation moves the forearm laterally"
