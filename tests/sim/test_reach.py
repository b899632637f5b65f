"""sim.reach: the UR5e's IK along a path and the base placement search (``--placement auto``)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rehablfd.errors import ParameterError
from rehablfd.geometry import frames
from rehablfd.patients import library
from rehablfd.sim import reach, ur5e_dh
from rehablfd.sim.posing import solve_robot
from rehablfd.sim.scene import SimConfig
from rehablfd.sim.world import SimWorld

pytestmark = pytest.mark.sim

LIMB_M = 0.57
RESIDUAL_M = 1e-3  # ground truth: the robot's IK residual along the path at the chosen base
ROT_RESIDUAL_RAD = math.radians(0.5)


@pytest.fixture(scope="module")
def d1() -> tuple[np.ndarray, np.ndarray]:
    """PNF D1 at the demonstrator's size (body frame): the fixed base cannot reach its start."""
    _, p, q = library.wrist_path("pnf_d1_flexion", LIMB_M, duration_s=6.0, fps=50.0)
    return p, q


def _tcp() -> np.ndarray:
    cfg = SimConfig()
    return reach.tcp_offset(cfg.handle_length, cfg.tcp_rotvec)


def _fk_residuals(
    T_world_base: np.ndarray,
    T_world_body: np.ndarray,
    p: np.ndarray,
    q: np.ndarray,
    joints: np.ndarray,
) -> tuple[float, float]:
    """Worst position [m] and rotation [rad] residual of ur5e_dh.fk_flange(q) against the path."""
    T_base_body = frames.invert(T_world_base) @ T_world_body
    ep = er = 0.0
    for i in range(len(p)):
        target = T_base_body @ frames.from_pose(p[i], q[i])
        got = ur5e_dh.fk_flange(joints[i]) @ _tcp()
        ep = max(ep, float(np.linalg.norm(got[:3, 3] - target[:3, 3])))
        c = (np.trace(got[:3, :3].T @ target[:3, :3]) - 1.0) / 2.0
        er = max(er, math.acos(min(1.0, max(-1.0, c))))
    return ep, er


def test_tcp_offset_matches_the_simulated_handle() -> None:
    world = SimWorld(config=SimConfig(visual_meshes=False))
    qj = np.array([0.3, -1.5, 1.7, -1.6, -1.4, 0.4])
    for name, a in zip(ur5e_dh.JOINT_NAMES, qj, strict=True):
        world.data.qpos[world.model.jnt_qposadr[world.model.joint(name).id]] = a
    from rehablfd.sim._mujoco import mujoco

    mujoco.mj_kinematics(world.model, world.data)
    sid = world.model.site("tcp").id
    want = world.T_world_base @ ur5e_dh.fk_flange(qj) @ _tcp()
    assert np.linalg.norm(world.data.site_xpos[sid] - want[:3, 3]) < 1e-6  # [m]
    assert np.allclose(world.data.site_xmat[sid].reshape(3, 3), want[:3, :3], atol=1e-6)


def _trunk(world: SimWorld) -> tuple[np.ndarray, np.ndarray, float]:
    seat, up = np.asarray(world.patient.trunk_position), world.T_world_body[:3, 2]
    return seat + 0.05 * up, seat + (world.patient.trunk_height - 0.05) * up, 0.13


def test_auto_reaches_a_path_the_fixed_base_cannot() -> None:
    """Forward flexion to 150°: the fixed base's arm straightens half-way; a chosen base reaches it all."""
    _, p, q = library.wrist_path("forward_flexion", LIMB_M, duration_s=6.0, fps=50.0)
    world = SimWorld(config=SimConfig(visual_meshes=False))
    fixed = reach.path_reach(world.T_world_base, world.T_world_body, p[::6], q[::6], _tcp())
    assert not fixed.reached and fixed.worst_residual_m > 10 * RESIDUAL_M
    k = round(fixed.worst_phase * (len(p[::6]) - 1)) * 6
    with pytest.raises(ParameterError, match="unreachable"):  # the simulator agrees
        solve_robot(world.model, world.data, world.T_world_body @ frames.from_pose(p[k], q[k]))

    chosen = reach.choose_base(
        "forward_flexion",
        world.T_world_body,
        world.patient.trunk_position,
        world.patient.side,
        p,
        q,
        _tcp(),
        trunk=_trunk(world),
    )
    assert chosen.margin_m >= reach.MIN_MARGIN_M
    T_base = reach.base_transform(chosen.position, math.radians(chosen.yaw_deg))
    # ground truth 1: UR's DH forward kinematics of the solved joints, at every sample of the path
    full = reach.path_reach(T_base, world.T_world_body, p, q, _tcp())
    assert full.reached
    ep, er = _fk_residuals(T_base, world.T_world_body, p, q, full.q)
    assert ep < RESIDUAL_M and er < ROT_RESIDUAL_RAD
    assert (
        np.max(np.abs(np.diff(full.q, axis=0))) < 0.3
    )  # [rad] one continuous branch along the path
    # ground truth 2: the simulator built with that base poses the robot where the fixed one failed
    moved = SimWorld(
        config=SimConfig(
            visual_meshes=False,
            robot_base_position=chosen.position,
            robot_base_yaw_deg=chosen.yaw_deg,
        )
    )
    assert np.allclose(
        moved.T_world_body, world.T_world_body, atol=1e-9
    )  # the patient did not move
    solve_robot(moved.model, moved.data, moved.T_world_body @ frames.from_pose(p[k], q[k]))


def test_a_base_whose_forearm_crosses_the_trunk_is_not_taken(
    d1: tuple[np.ndarray, np.ndarray],
) -> None:
    """PNF D1 from (0.65, 0.3, 0.3) m off the seat: reached with margin, but the robot's forearm
    passes through the trunk at the path's ends; with the trunk, no base of the grid is taken."""
    p, q = d1
    world = SimWorld(config=SimConfig(visual_meshes=False))
    seat = np.asarray(world.patient.trunk_position)
    pos = seat + np.array([0.65, 0.3, 0.3])
    T = reach.base_transform(pos, math.atan2(0.3, 0.65))
    free = reach.path_reach(T, world.T_world_body, p[::6], q[::6], _tcp())
    assert free.reached and free.margin_m > reach.MIN_MARGIN_M
    blocked = reach.path_reach(T, world.T_world_body, p[::6], q[::6], _tcp(), trunk=_trunk(world))
    assert blocked.margin_m < 0.0  # [m] the forearm's capsule inside the trunk's
    with pytest.raises(ParameterError, match=r"pnf_d1_flexion: .*best margin -?\d"):
        reach.choose_base(
            "pnf_d1_flexion",
            world.T_world_body,
            seat,
            world.patient.side,
            p,
            q,
            _tcp(),
            trunk=_trunk(world),
        )


def test_an_impossible_path_is_refused_in_one_line(d1: tuple[np.ndarray, np.ndarray]) -> None:
    p, q = d1
    world = SimWorld(config=SimConfig(visual_meshes=False))
    far = p * 3.0  # a 1.7 m arm: out of the UR5e's reach from any base of the grid
    with pytest.raises(ParameterError) as err:
        reach.choose_base(
            "giant_reach",
            world.T_world_body,
            world.patient.trunk_position,
            world.patient.side,
            far[::25],
            q[::25],
            _tcp(),
        )
    msg = str(err.value)
    assert "\n" not in msg and "giant_reach" in msg and "best margin" in msg
    best = float(msg.split("best margin ")[1].split(" mm")[0])
    assert best < reach.MIN_MARGIN_M * 1e3


@settings(max_examples=8, deadline=None)
@given(
    st.lists(
        st.tuples(st.floats(-0.8, 0.8), st.floats(0.0, 0.9), st.floats(0.0, 0.45)),
        min_size=1,
        max_size=4,
    )
)
def test_the_chosen_base_keeps_its_distance_from_the_trunk(
    d1: tuple[np.ndarray, np.ndarray], extra: list[tuple[float, float, float]]
) -> None:
    """Candidates too close to the trunk (some of them the best reach) are never chosen."""
    p, q = d1
    world = SimWorld(config=SimConfig(visual_meshes=False))
    seat = np.asarray(world.patient.trunk_position)
    offsets = [(0.65, 0.3, 0.3), (0.25, 0.2, 0.3), (0.1, 0.3, 0.3), *extra]
    # (0.65, 0.3, 0.3) reaches the path (the test above), so a base is always chosen
    chosen = reach.choose_base(
        "pnf_d1_flexion",
        world.T_world_body,
        seat,
        world.patient.side,
        p[::12],
        q[::12],
        _tcp(),
        offsets=offsets,
    )
    d = np.asarray(chosen.position) - seat
    assert math.hypot(d[0], d[1]) >= reach.MIN_TRUNK_CLEARANCE_M - 1e-12
    assert chosen.trunk_clearance_m >= reach.MIN_TRUNK_CLEARANCE_M


def test_no_candidate_clear_of_the_trunk_is_refused(d1: tuple[np.ndarray, np.ndarray]) -> None:
    p, q = d1
    world = SimWorld(config=SimConfig(visual_meshes=False))
    with pytest.raises(ParameterError, match="from the trunk"):
        reach.choose_base(
            "pnf_d1_flexion",
            world.T_world_body,
            world.patient.trunk_position,
            1.0,
            p,
            q,
            _tcp(),
            offsets=[(0.2, 0.2, 0.0), (0.0, 0.3, 0.1)],
        )


@settings(max_examples=30, deadline=None)
@given(
    st.tuples(st.floats(-1, 1), st.floats(-1, 1), st.floats(-1, 1)), st.floats(0.0, math.pi - 1e-3)
)
def test_rot_log_inverts_the_rotation_vector(
    axis: tuple[float, float, float], angle: float
) -> None:
    a = np.asarray(axis)
    if np.linalg.norm(a) < 1e-3:
        return
    rv = angle * a / np.linalg.norm(a)
    r = reach.tcp_offset(0.0, rv)[:3, :3]
    assert np.allclose(reach._rot_log(r), rv, atol=1e-6)
