"""Posing the scene at reset: the robot's IK to the start TCP pose, the patient's arm IK with the
wrist in the handle, and the grip weld written in that relative pose (not MjSpec's default)."""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from rehablfd.errors import ParameterError
from rehablfd.geometry import frames
from rehablfd.sim import ur5e_dh
from rehablfd.sim._mujoco import mujoco
from rehablfd.sim.ik import solve_site_pose
from rehablfd.sim.patient import JOINT_NAMES, PatientSpec

Array = NDArray[np.float64]

#: seeds of the robot IK, tried in order (elbow up, wrist down, the arm along the base's −x)
ROBOT_IK_SEEDS: tuple[tuple[float, ...], ...] = (
    (0.0, -1.9, 1.9, -1.57, -1.57, 0.0),
    (0.0, -1.2, 1.5, -1.9, -1.57, 0.0),
    (0.5, -1.5, 1.8, -1.8, -1.57, 0.0),
    (-0.5, -1.5, 1.8, -1.8, -1.57, 0.0),
)
ROBOT_POS_TOL = 1e-4  # [m] IK residual accepted for the robot
ROBOT_ROT_TOL = 1e-3  # [rad]
PATIENT_POS_TOL = 2e-3  # [m] the wrist may sit this far from the handle at reset
PATIENT_ROT_TOL = math.radians(3.0)


def solve_robot(model: mujoco.MjModel, data: mujoco.MjData, t_world_tcp: Array) -> Array:
    """Robot joint angles [rad] putting site ``tcp`` at ``T_world_tcp``; raises
    :class:`ParameterError` when no seed converges."""
    best = None
    for seed in ROBOT_IK_SEEDS:
        res = solve_site_pose(model, data, "tcp", list(ur5e_dh.JOINT_NAMES),
                              t_world_tcp[:3, 3], t_world_tcp[:3, :3], np.array(seed))
        if best is None or (res.position_error + 0.1 * res.rotation_error
                            < best.position_error + 0.1 * best.rotation_error):
            best = res
        if res.position_error < 0.1 * ROBOT_POS_TOL and res.rotation_error < 0.1 * ROBOT_ROT_TOL:
            break
    if best is None or best.position_error > ROBOT_POS_TOL or best.rotation_error > ROBOT_ROT_TOL:
        pe = math.inf if best is None else best.position_error
        re = math.inf if best is None else best.rotation_error
        raise ParameterError(
            f"start pose unreachable by the robot: IK error {pe * 1e3:.1f} mm, {math.degrees(re):.1f} deg"
        )
    return best.q


def solve_patient(model: mujoco.MjModel, data: mujoco.MjData, patient: PatientSpec, t_world_tcp: Array) -> None:
    """Pose the arm's hinges (girdle at rest) so that the wrist frame is the TCP frame, preferring
    the passive springs' rest angles in the free (swivel) direction; leaves ``data`` posed."""
    rest = np.array([math.radians(patient.joint(j).rest_deg) for j in JOINT_NAMES])
    init = rest.copy()
    init[JOINT_NAMES.index("elbow_flexion")] = math.radians(80.0)
    res = solve_site_pose(model, data, "patient/wrist", [f"patient/{j}" for j in JOINT_NAMES],
                          t_world_tcp[:3, 3], t_world_tcp[:3, :3], init, q_rest=rest, max_iterations=500)
    if res.position_error > PATIENT_POS_TOL or res.rotation_error > PATIENT_ROT_TOL:
        raise ParameterError(
            f"start pose outside the patient's reach or range of motion: wrist "
            f"{res.position_error * 1e3:.1f} mm and {math.degrees(res.rotation_error):.1f} deg from the handle"
        )


def weld_grip_as_is(model: mujoco.MjModel, data: mujoco.MjData) -> None:
    """Write the ``grip`` weld's relative pose (hand in handle) from the current state, anchored
    at the hand body's origin, i.e. the wrist centre (MuJoCo weld data: anchor, relpos, relquat,
    torquescale)."""
    mujoco.mj_kinematics(model, data)
    handle, hand = model.body("handle").id, model.body("patient/hand").id
    t_w_handle = frames.transform(data.xmat[handle].reshape(3, 3), data.xpos[handle])
    t_w_hand = frames.transform(data.xmat[hand].reshape(3, 3), data.xpos[hand])
    rel_p, rel_q = frames.to_pose(frames.invert(t_w_handle) @ t_w_hand)
    eq = model.eq_data[model.equality("grip").id]
    eq[0:3] = 0.0
    eq[3:6] = rel_p
    eq[6:10] = rel_q
    eq[10] = 1.0
