"""The hardware capture path (``rehab register --robot ur5e``) with a stand-in RTDE receive
interface and the simulated camera's frames: same code, no robot."""

from __future__ import annotations

import numpy as np
import pytest

from rehablfd.backends.ur5e import wrist_camera as live
from rehablfd.backends.ur5e.conversions import ur_from_pose
from rehablfd.geometry import frames
from rehablfd.registration import views
from rehablfd.sim.cameras.wrist.calibration import SIM_T_FLANGE_WRIST_CAM

#: as the simulated registration (tests/registration/test_sim_register.py)
ORIGIN_ATOL_M = 0.017
GRASP_ATOL_M = 0.0035
TCP_ATOL_M = 1e-9
#: issue 8's goal for the limb length, met by the two-step workflow for this patient in simulation
LIMB_ATOL_M = 0.010


class FakeReceive:
    """Reports the TCP pose of the flange pose it is told, through a TCP offset."""

    def __init__(self, T_flange_tcp: np.ndarray) -> None:
        self.T_flange_tcp = T_flange_tcp
        self.T_base_flange = np.eye(4)

    def getActualTCPPose(self) -> list[float]:
        return ur_from_pose(*frames.to_pose(self.T_base_flange @ self.T_flange_tcp))


def test_flange_pose_undoes_the_tcp_offset() -> None:
    tcp = frames.from_pose([0.0, 0.0, 0.1], [np.cos(0.3), np.sin(0.3), 0.0, 0.0])
    rx = FakeReceive(tcp)
    rx.T_base_flange = frames.from_pose([0.3, -0.2, 0.5], [0.5, 0.5, -0.5, 0.5])
    np.testing.assert_allclose(live.flange_pose(rx, tcp), rx.T_base_flange, atol=TCP_ATOL_M)


@pytest.mark.slow
def test_capture_and_register_from_stand_in_hardware() -> None:
    from rehablfd.sim.cameras.wrist.patient import patient_scene
    from rehablfd.sim.cameras.wrist.register import (
        calibrate_sim_hand_eye,
        registration_errors,
        viewing_poses,
    )
    from rehablfd.sim.cameras.wrist.scene import WristCameraRenderer
    from rehablfd.sim.patient import PatientSpec
    from rehablfd.sim.scene import SimConfig
    from rehablfd.sim.world import SimWorld

    world = SimWorld(PatientSpec(limb_length=0.58), SimConfig(visual_meshes=False))
    world.reset()
    he = calibrate_sim_hand_eye(world)
    cams = viewing_poses(world, 4, 0)
    T_base_world = frames.invert(np.asarray(world.T_world_base))
    tcp = frames.from_pose([0.0, 0.0, 0.1], [1.0, 0.0, 0.0, 0.0])
    rx = FakeReceive(tcp)
    asked: list[str] = []
    with WristCameraRenderer(patient_scene(world), he.intrinsics) as r:

        def stream():  # type: ignore[no-untyped-def]
            for t in cams:  # the camera reads the pose after the frames of each view
                rx.T_base_flange = T_base_world @ t @ frames.invert(SIM_T_FLANGE_WRIST_CAM)
                frame = r.render(t)
                for _ in range(live.SETTLE_FRAMES):
                    yield frame

        camera = live.RobotWristCamera(rx, stream(), he.intrinsics, tcp, asked.append)
        captured = views.capture_views(camera, len(cams))
    assert len(asked) == 4 and "press Enter" in asked[0]
    reg = views.register_from_views(captured, he, "right")
    e = registration_errors(world, reg)
    assert reg.n_views == 4
    assert (
        e["registration_origin_error_m"] < ORIGIN_ATOL_M and e["grasp_point_error_m"] < GRASP_ATOL_M
    )


@pytest.mark.slow
def test_two_posture_capture_from_stand_in_hardware() -> None:
    """``rehab register --robot ur5e``'s default: the limb length from views in the standard
    posture, the body frame and the handle from views at the exercise's start (elbow flexion's
    hanging arm, where one posture alone misses the limb-length goal)."""
    from rehablfd.experiments.common import EXERCISES
    from rehablfd.sim.cameras.wrist.patient import patient_scene
    from rehablfd.sim.cameras.wrist.register import (
        calibrate_sim_hand_eye,
        registration_errors,
        viewing_poses,
    )
    from rehablfd.sim.cameras.wrist.scene import WristCameraRenderer
    from rehablfd.sim.patient import PatientSpec
    from rehablfd.sim.scene import SimConfig
    from rehablfd.sim.world import SimWorld

    world = SimWorld(PatientSpec(limb_length=0.58), SimConfig(visual_meshes=False))
    world.reset()
    he = calibrate_sim_hand_eye(world)
    T_base_world = frames.invert(np.asarray(world.T_world_base))
    rx = FakeReceive(np.eye(4))
    path = (
        next(e for e in EXERCISES if e.name == "elbow_flexion")
        .exercise(0.61)
        .dmp.reference_path(0.58)
    )
    start = path.sample(path.s_start)
    said: list[str] = []
    asked: list[str] = []

    def stream():  # type: ignore[no-untyped-def]
        for step in range(2):  # the operator moves the patient between the steps
            if step == 1:
                world.reset(np.asarray(start.position, float), np.asarray(start.quaternion, float))
            with WristCameraRenderer(patient_scene(world), he.intrinsics) as r:
                for t in viewing_poses(world, 4, step):
                    rx.T_base_flange = T_base_world @ t @ frames.invert(SIM_T_FLANGE_WRIST_CAM)
                    frame = r.render(t)
                    for _ in range(live.SETTLE_FRAMES):
                        yield frame

    camera = live.RobotWristCamera(rx, stream(), he.intrinsics, np.eye(4), asked.append)
    standard, at_start = views.capture_two_postures(camera, 4, said.append)
    assert len(standard) == len(at_start) == 4 and len(asked) == 8
    assert "standard posture" in said[0] and "start posture" in said[5]
    reg = views.register_two_postures(standard, at_start, he, "right")
    e = registration_errors(world, reg)
    assert e["registration_limb_length_error_m"] <= LIMB_ATOL_M
    assert (
        e["registration_origin_error_m"] < ORIGIN_ATOL_M and e["grasp_point_error_m"] < GRASP_ATOL_M
    )
