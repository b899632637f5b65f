"""SimWorld: reset and registration ground truth, patients of several builds and postures,
long-run stability, reproducibility."""

from __future__ import annotations

import math

import numpy as np
import pytest
from sim_helpers import elbow_twist_base, fresh_backend, world_force

from rehablfd.backends.mujoco_ur5e import MujocoUR5eBackend
from rehablfd.errors import ParameterError
from rehablfd.geometry import frames
from rehablfd.geometry import quaternion as quat
from rehablfd.sim.behaviours import Spasm, Tremor, combine
from rehablfd.sim.patient import REPORTED_JOINTS, PatientSpec
from rehablfd.sim.scene import SimConfig
from rehablfd.sim.sensor import FtNoise
from rehablfd.sim.world import SimWorld

pytestmark = pytest.mark.sim

WRIST_IN_HANDLE_M = 1e-3  # wrist centre vs TCP after reset
POSE_ATOL_M = 1e-3  # TCP pose read through T_base_body vs the requested body-frame pose
ROT_ATOL_RAD = math.radians(0.2)
RELAXED_FORCE_N = 2.0  # 60 s holding a relaxed arm: the zeroed reading stays below
STRETCH_M = 2e-3


def test_reset_puts_the_wrist_in_the_handle_at_the_requested_body_pose(world: SimWorld) -> None:
    p_body = np.array([0.05, 0.22, -0.30])
    q_body = quat.from_rotvec([0.0, 0.0, 0.3])
    q_body = quat.multiply(q_body, world.default_start_pose()[1])
    world.reset(p_body, q_body)
    assert world.grip_stretch() < WRIST_IN_HANDLE_M
    b = MujocoUR5eBackend(world, ft_noise=FtNoise.ideal())
    r = b.read()
    t_body_tcp = frames.invert(world.T_base_body) @ frames.from_pose(
        r.tcp_position, r.tcp_quaternion
    )
    p, q = frames.to_pose(t_body_tcp)
    np.testing.assert_allclose(p, p_body, atol=POSE_ATOL_M)
    assert float(quat.angle_between(q, q_body)) < ROT_ATOL_RAD
    np.testing.assert_allclose(world.wrist_position_body(), p_body, atol=POSE_ATOL_M)
    assert world.time == 0.0
    np.testing.assert_allclose(r.wrench, 0.0, atol=1e-9)


def test_default_start_is_elbow_at_ninety(world: SimWorld) -> None:
    world.reset()
    a = world.patient_joint_angles()
    # 90° by IK; the compliant shoulder girdle then rises a little as the robot takes the
    # forearm's weight (it is preloaded for a freely hanging arm)
    assert a["elbow_flexion"] == pytest.approx(90.0, abs=5.0)
    for name in (
        "shoulder_abduction",
        "shoulder_flexion",
        "shoulder_rotation",
        "forearm_pronation",
    ):
        assert abs(a[name]) < 5.0, (name, a[name])
    assert set(a) == set(REPORTED_JOINTS)


@pytest.mark.parametrize(
    "spec",
    [
        PatientSpec(limb_length=0.50),
        PatientSpec(limb_length=0.61, body_mass=95.0),
        PatientSpec(arm="left"),
        PatientSpec(trunk_yaw_deg=-20.0),
        PatientSpec(trunk_yaw_deg=15.0, trunk_lean_deg=10.0),
    ],
    ids=["L0.50", "L0.61", "left", "yaw-20", "yaw+15-lean10"],
)
def test_patients_of_several_builds_and_postures(spec: PatientSpec) -> None:
    w = SimWorld(spec, SimConfig(visual_meshes=False))
    assert w.grip_stretch() < WRIST_IN_HANDLE_M
    # the body frame is the trunk's: x rotated by the yaw, z tilted forward by the lean
    x_world = w.T_world_body[:3, 0]
    yaw = math.radians(spec.trunk_yaw_deg)
    assert math.degrees(math.atan2(x_world[1], x_world[0])) == pytest.approx(
        spec.trunk_yaw_deg, abs=1e-6
    )
    z_world = w.T_world_body[:3, 2]
    forward = np.array([-math.sin(yaw), math.cos(yaw), 0.0])
    assert math.degrees(math.asin(z_world @ forward)) == pytest.approx(
        spec.trunk_lean_deg, abs=1e-6
    )
    # origin at the exercising shoulder, half a shoulder width from the trunk's axis
    np.testing.assert_allclose(
        w.T_world_body[:3, 3], w.data.site("patient/shoulder_rest").xpos, atol=1e-12
    )
    assert w.girdle_displacement_body().shape == (3,)
    b = MujocoUR5eBackend(w, ft_noise=FtNoise.ideal())
    with b:
        for _ in range(200):
            b.send(elbow_twist_base(w, 0.4), 2.0)
            b.wait_period()
        assert b.read().fault == ""


def test_unreachable_start_is_refused_and_leaves_the_world_as_it_was(world: SimWorld) -> None:
    b = fresh_backend(world)
    q_before = world.data.qpos.copy()
    with pytest.raises(ParameterError, match="reach"):
        world.reset(np.array([0.0, 0.9, 0.0]))  # 0.9 m in front of the shoulder: beyond the arm
    with pytest.raises(ParameterError, match="start_position_body"):
        world.reset(np.array([0.0, np.nan, 0.0]))
    np.testing.assert_array_equal(world.data.qpos, q_before)
    with b:
        for _ in range(50):
            b.wait_period()
        assert b.read().fault == ""
    assert world.grip_stretch() < WRIST_IN_HANDLE_M


@pytest.mark.slow
def test_sixty_seconds_relaxed_is_stable(world: SimWorld) -> None:
    b = fresh_backend(world, noise=FtNoise())
    angles0 = world.patient_joint_angles()
    worst_force = worst_stretch = 0.0
    with b:
        for k in range(30_000):  # 60 s at 500 Hz
            b.wait_period()
            if k % 50 == 0:
                r = b.read()
                assert r.fault == "", f"t = {r.stamp:.2f} s: {r.fault}"
                truth = np.array([r.extra[n] for n in ("true_fx", "true_fy", "true_fz")])
                worst_force = max(worst_force, float(np.linalg.norm(truth)))
                worst_stretch = max(worst_stretch, r.extra["grip_stretch"])
    assert np.all(np.isfinite(world.data.qpos)) and np.all(np.isfinite(world.data.qvel))
    assert worst_force < RELAXED_FORCE_N, f"relaxed arm: {worst_force:.2f} N after zeroing"
    assert worst_stretch < STRETCH_M
    angles1 = world.patient_joint_angles()
    for name, a0 in angles0.items():
        if math.isnan(a0):  # undefined at rest (the plane of a hanging arm) stays undefined
            assert math.isnan(angles1[name]), name
        else:
            assert abs(angles1[name] - a0) < 1.0, (name, a0, angles1[name])


@pytest.mark.slow
def test_thirty_seconds_of_exercise_with_tremor_and_spasms_is_stable(world: SimWorld) -> None:
    b = fresh_backend(
        world, combine(Tremor(8.0, 3.0), Spasm(t_start=12.0, torque=2.0, duration=1.0)), FtNoise()
    )
    worst = 0.0
    with b:
        for k in range(15_000):
            omega = 0.6 * math.sin(2 * math.pi * k * 0.002 / 4.0)  # elbow 90° ± 22°, 4 s period
            b.send(elbow_twist_base(world, omega), 2.0)
            b.wait_period()
            if k % 25 == 0:
                r = b.read()
                assert r.fault == "", f"t = {r.stamp:.2f} s: {r.fault}"
                worst = max(worst, float(np.linalg.norm(world_force(world, r.wrench))))
    assert worst < 40.0, (
        f"peak force {worst:.1f} N for a relaxed arm moved at 0.6 rad/s with a 2 N m spasm"
    )


def test_same_seeds_reproduce_the_run_exactly() -> None:
    def run(seed: int) -> np.ndarray:
        w = SimWorld(PatientSpec(seed=seed), SimConfig(visual_meshes=False))
        w.set_behaviour(Tremor(6.0, 2.0))  # seeded by the patient
        b = MujocoUR5eBackend(w, ft_noise=FtNoise())  # seeded by the patient too
        out = []
        with b:
            for _k in range(200):
                r = b.read()
                out.append(np.concatenate((r.tcp_position, r.wrench)))
                b.send(np.array([0.02, 0.0, 0.0, 0.0, 0.0, 0.0]), 1.0)
                b.wait_period()
        return np.array(out)

    a, again, other = run(4), run(4), run(5)
    np.testing.assert_array_equal(a, again)
    assert not np.allclose(a[:, 3:], other[:, 3:])
