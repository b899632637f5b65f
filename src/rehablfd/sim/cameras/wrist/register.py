"""Registration of the simulated patient through the simulated wrist camera.

:func:`register_in_simulation` does on a :class:`rehablfd.sim.world.SimWorld` what
``rehab register`` does on the UR5e: hand-eye calibration (simulated board views,
:mod:`rehablfd.sim.cameras.wrist.calibration`), then ``views`` wrist-camera images of the patient
from robot poses in front of them (:class:`~rehablfd.sim.cameras.wrist.camera.SimWristCamera`
renders what the camera sees), measured and fused with the estimated mount by the same view loop
as on the robot (:mod:`rehablfd.registration.views`). :func:`register_for_exercise` is the
clinic's two steps (the limb length in the standard posture, the body frame and the handle in the
exercise's start posture; docs/registration.md). :func:`registration_errors` compares the result
with the simulator's ground truth (the keys of ``summary.json``).

The viewing poses alternate between a side view (the camera ~1.1 m from the exercising shoulder,
~56° to the exercising side: the arm is seen across, its elbow not hidden behind the forearm) and
a frontal view (~1.3 m in front, slightly to that side: both shoulders seen squarely), above the
shoulder and looking at the upper trunk; each view after the first two jitters the eye by up to ±10 cm and
the aim by ±3 cm (``seed``). An eye beyond :data:`UR5E_REACH_M` (less a 5 cm margin)
from the robot's shoulder joint is pulled back along the line to it.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from rehablfd.errors import ParameterError
from rehablfd.geometry import frames
from rehablfd.registration.camera import CapturedView
from rehablfd.registration.fusion import CameraRegistration
from rehablfd.registration.handeye import HandEye, calibrate_hand_eye
from rehablfd.registration.views import capture_views, register_from_views, register_two_postures
from rehablfd.sim.cameras.wrist.calibration import (
    SIM_INTRINSICS,
    look_at,
    simulate_calibration_views,
)
from rehablfd.sim.cameras.wrist.camera import SimWristCamera
from rehablfd.sim.cameras.wrist.patient import sim_truth

Array = NDArray[np.float64]
#: UR5e reach from the shoulder joint [m] (850 mm arm), and the shoulder joint above the base [m]
UR5E_REACH_M = 0.85
UR5E_SHOULDER_Z_M = 0.1625
REACH_MARGIN_M = 0.05
#: nominal eyes (alternating: a frontal view for the shoulders, a side view for the arm) and aim,
#: in the body frame [m], for a right arm (x mirrored for a left one)
EYES_BODY = (np.array([0.9, 0.6, 0.1]), np.array([0.3, 1.25, 0.2]))
AIM_BODY = np.array([-0.15, 0.1, -0.18])


#: board poses of the simulated hand-eye calibration (the hardware command's default is the same)
CALIBRATION_POSES = 20


def calibrate_sim_hand_eye(world: Any, seed: int = 0) -> HandEye:
    """Hand-eye calibration on :data:`CALIBRATION_POSES` simulated board views (board on a table
    beside the robot, 0.2 px corner noise)."""
    T_base_board = frames.transform(np.eye(3), np.array([0.35, -0.25, 0.0]))
    v = simulate_calibration_views(T_base_board, n_poses=CALIBRATION_POSES, seed=seed)
    return calibrate_hand_eye(v.T_base_flanges, v.T_cam_boards, SIM_INTRINSICS)


def viewing_poses(world: Any, views: int, seed: int) -> list[Array]:
    """``T_world_cam`` of each view (module docstring)."""
    rng = np.random.default_rng(seed)
    sx = 1.0 if world.patient.arm == "right" else -1.0
    mirror = np.array([sx, 1.0, 1.0])
    T_wb = np.asarray(world.T_world_body, float)
    shoulder_joint = frames.apply(
        np.asarray(world.T_world_base, float), [0.0, 0.0, UR5E_SHOULDER_Z_M]
    )
    out = []
    for i in range(views):
        jitter_eye = np.zeros(3) if i < 2 else rng.uniform(-0.10, 0.10, 3)
        jitter_aim = np.zeros(3) if i < 2 else rng.uniform(-0.03, 0.03, 3)
        eye = frames.apply(T_wb, mirror * (EYES_BODY[i % 2] + jitter_eye))
        aim = frames.apply(T_wb, mirror * (AIM_BODY + jitter_aim))
        reach = float(np.linalg.norm(eye - shoulder_joint))
        if reach > UR5E_REACH_M - REACH_MARGIN_M:  # pull the eye back into the robot's reach
            eye = shoulder_joint + (eye - shoulder_joint) * (UR5E_REACH_M - REACH_MARGIN_M) / reach
        out.append(look_at(eye, aim))
    return out


def capture_sim_views(
    world: Any,
    T_world_cams: list[Array],
    *,
    hand_eye: HandEye,
    markers: bool = True,
    second_person: bool = False,
    seed: int = 0,
) -> list[CapturedView]:
    """The views at ``T_world_cams`` through the one view loop (:func:`rehablfd.registration.views.capture_views`)."""
    with SimWristCamera(
        world,
        T_world_cams,
        hand_eye.intrinsics,
        markers=markers,
        second_person=second_person,
        seed=seed,
    ) as cam:
        return capture_views(cam, len(T_world_cams))


def register_views(
    world: Any,
    T_world_cams: list[Array],
    *,
    hand_eye: HandEye,
    markers: bool = True,
    second_person: bool = False,
    seed: int = 0,
    origin: str = "keypoints",
) -> CameraRegistration:
    """Render, measure and fuse the views at ``T_world_cams`` (rejections are kept in the result;
    :class:`~rehablfd.errors.RehabError` if none is usable; ``origin``: see
    :func:`~rehablfd.registration.fusion.fuse_views`)."""
    captured = capture_sim_views(
        world,
        T_world_cams,
        hand_eye=hand_eye,
        markers=markers,
        second_person=second_person,
        seed=seed,
    )
    return register_from_views(captured, hand_eye, str(world.patient.arm), origin=origin)


def register_in_simulation(
    world: Any, *, views: int = 4, seed: int = 0, origin: str = "keypoints"
) -> CameraRegistration:
    """Register ``world``'s patient with the simulated wrist camera (module docstring).

    Call it with the patient in the start posture (after ``world.reset(...)``); it does not move
    the simulated robot or change the world. Four views (two side, two frontal) by default: with
    three the 0.50 m / −20° patient's origin error is 15.4 mm, just over issue 8's 15 mm.
    """
    if views < 1:
        raise ParameterError(f"views: expected >= 1, got {views}")
    he = calibrate_sim_hand_eye(world, seed=seed)
    return register_views(
        world, viewing_poses(world, views, seed), hand_eye=he, seed=seed, origin=origin
    )


def register_for_exercise(
    world: Any,
    start_position_body: Array,
    start_quaternion_body: Array,
    *,
    views: int = 4,
    seed: int = 0,
    origin: str = "keypoints",
) -> CameraRegistration:
    """The clinic's two-step registration (docs/registration.md): the patient first holds the
    **standard posture** (``SimWorld.default_start_pose``: elbow at 90°, forearm forward, thumb
    up), in which ``views`` views measure the limb length; then takes the exercise's **start
    posture** (the TCP at ``start_*_body``, body-frame rest axes, as ``SimWorld.reset``), in which
    ``views`` more measure the body frame and the handle the robot will grasp.

    Both stages share one hand-eye calibration. The world is left in the start posture (reset
    there: the clock restarts, the wrench is zeroed).
    """
    if views < 1:
        raise ParameterError(f"views: expected >= 1, got {views}")
    he = calibrate_sim_hand_eye(world, seed=seed)
    p_std, q_std = world.default_start_pose()
    world.reset(p_std, q_std)
    standard = capture_sim_views(world, viewing_poses(world, views, seed), hand_eye=he, seed=seed)
    world.reset(np.asarray(start_position_body, float), np.asarray(start_quaternion_body, float))
    at_start = capture_sim_views(
        world, viewing_poses(world, views, seed + 1), hand_eye=he, seed=seed + 1
    )
    return register_two_postures(standard, at_start, he, str(world.patient.arm), origin=origin)


def _angle_deg(r: Array) -> float:
    return float(np.degrees(np.arccos(np.clip((np.trace(r) - 1.0) / 2.0, -1.0, 1.0))))


def registration_errors(world: Any, reg: CameraRegistration) -> dict[str, float]:
    """Errors of ``reg`` against ``world``'s ground truth (the ``summary.json`` keys) [m], [deg]."""
    tr = sim_truth(world)
    e_body = frames.invert(tr.T_base_body) @ reg.T_base_body
    yaw_true = np.arctan2(tr.T_base_body[1, 0], tr.T_base_body[0, 0])
    yaw_est = np.arctan2(reg.T_base_body[1, 0], reg.T_base_body[0, 0])
    dyaw = (np.degrees(yaw_est - yaw_true) + 180.0) % 360.0 - 180.0
    return {
        "registration_limb_length_error_m": abs(reg.limb_length_m - tr.limb_length_m),
        "registration_origin_error_m": float(np.linalg.norm(e_body[:3, 3])),
        "registration_origin_error_rest_m": float(
            np.linalg.norm(reg.T_base_body[:3, 3] - tr.T_base_body_rest[:3, 3])
        ),
        "registration_yaw_error_deg": abs(float(dyaw)),
        "registration_rotation_error_deg": _angle_deg(e_body[:3, :3]),
        "grasp_point_error_m": float(
            np.linalg.norm(reg.T_base_grasp[:3, 3] - tr.T_base_grasp[:3, 3])
        ),
        "grasp_rotation_error_deg": _angle_deg(
            tr.T_base_grasp[:3, :3].T @ reg.T_base_grasp[:3, :3]
        ),
    }
