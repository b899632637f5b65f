"""Posing the scene at reset: the robot's IK to the start TCP pose, the patient's arm IK with the
wrist in the handle, and the grip weld written in that relative pose (not MjSpec's default)."""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from rehablfd.errors import ParameterError
from rehablfd.geometry import frames
from rehablfd.sim import joint_angles as ja
from rehablfd.sim import ur5e_dh
from rehablfd.sim._mujoco import mujoco
from rehablfd.sim.ik import solve_site_pose
from rehablfd.sim.patient import HINGE_NAMES, SHOULDER_JOINT, PatientSpec
from rehablfd.sim.shoulder import elevation_limit_deg, rest_quaternion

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
        res = solve_site_pose(
            model,
            data,
            "tcp",
            list(ur5e_dh.JOINT_NAMES),
            t_world_tcp[:3, 3],
            t_world_tcp[:3, :3],
            np.array(seed),
        )
        if best is None or (
            res.position_error + 0.1 * res.rotation_error
            < best.position_error + 0.1 * best.rotation_error
        ):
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


#: how far [deg] the start pose may lie past the patient's range of motion (the soft stop's give)
START_ROM_TOLERANCE_DEG = 2.0


def _patient_joints() -> list[str]:
    return [f"patient/{SHOULDER_JOINT}"] + [f"patient/{j}" for j in HINGE_NAMES]


def rest_configuration(patient: PatientSpec) -> Array:
    """The arm's ``qpos`` at rest (the ball's quaternion, then the hinges [rad])."""
    shoulder = rest_quaternion(*patient.shoulder_rest_deg, patient.side)
    return np.concatenate(
        (shoulder, [math.radians(patient.joint(j).rest_deg) for j in HINGE_NAMES])
    )


def solve_patient(
    model: mujoco.MjModel, data: mujoco.MjData, patient: PatientSpec, t_world_tcp: Array
) -> None:
    """Pose the arm (girdle at rest) so that the wrist frame is the TCP frame, preferring the
    passive springs' rest posture in the free (swivel) direction; leaves ``data`` posed. Raises
    :class:`ParameterError` when the wrist cannot reach the handle, or only past the patient's
    range of motion."""
    rest = rest_configuration(patient)
    init = rest.copy()
    init[4 + HINGE_NAMES.index("elbow_flexion")] = math.radians(80.0)
    res = solve_site_pose(
        model,
        data,
        "patient/wrist",
        _patient_joints(),
        t_world_tcp[:3, 3],
        t_world_tcp[:3, :3],
        init,
        q_rest=rest,
        max_iterations=500,
    )
    if res.position_error > PATIENT_POS_TOL or res.rotation_error > PATIENT_ROT_TOL:
        raise ParameterError(
            f"start pose outside the patient's reach or range of motion: wrist "
            f"{res.position_error * 1e3:.1f} mm and {math.degrees(res.rotation_error):.1f} deg from the handle"
        )
    c = ja.shoulder_coordinates(res.q[:4].tolist(), patient.side)
    plane, elevation, psi = (
        math.degrees(c[k]) for k in ("plane_of_elevation", "elevation", "axial_rotation")
    )
    rom, tol = patient.rom, START_ROM_TOLERANCE_DEG
    limit = elevation_limit_deg(rom, plane)
    if elevation > limit + tol:
        raise ParameterError(
            f"start pose outside the patient's range of motion: shoulder elevation {elevation:.0f} deg "
            f"in the plane of elevation {plane:.0f} deg, beyond the patient's {limit:.0f} deg"
        )
    if (
        math.isfinite(psi)
        and not -rom.internal_rotation_deg - tol <= psi <= rom.external_rotation_deg + tol
    ):
        raise ParameterError(
            f"start pose outside the patient's range of motion: shoulder axial rotation {psi:.0f} deg, "
            f"beyond the patient's -{rom.internal_rotation_deg:g}..{rom.external_rotation_deg:g} deg"
        )


def pose_arm(
    model: mujoco.MjModel,
    data: mujoco.MjData,
    patient: PatientSpec,
    plane_deg: float,
    elevation_deg: float,
    axial_rotation_deg: float,
    hinges_deg: dict[str, float] | None = None,
) -> None:
    """Set the arm's joints (no IK, no dynamics): the ball at the arm model's plane of elevation,
    elevation and axial rotation [deg] (:func:`rehablfd.patients.arm_model.humerus_rotation`), the
    hinges at ``hinges_deg`` (0 where not given); runs ``mj_kinematics``."""
    from rehablfd.patients.arm_model import humerus_rotation
    from rehablfd.sim.shoulder import matrix_quaternion

    unknown = sorted(set(hinges_deg or {}) - set(HINGE_NAMES))
    if unknown:
        raise ParameterError(
            f"pose_arm: unknown hinge {', '.join(unknown)}, expected one of {', '.join(HINGE_NAMES)}"
        )
    j = model.joint(f"patient/{SHOULDER_JOINT}").id
    adr = model.jnt_qposadr[j]
    data.qpos[adr : adr + 4] = matrix_quaternion(
        humerus_rotation(plane_deg, elevation_deg, axial_rotation_deg), patient.side
    )
    for name in HINGE_NAMES:
        data.qpos[model.jnt_qposadr[model.joint(f"patient/{name}").id]] = math.radians(
            (hinges_deg or {}).get(name, 0.0)
        )
    mujoco.mj_kinematics(model, data)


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
