"""The one view loop (registration/views.py) behind the camera protocol (registration/camera.py):
the simulated wrist camera and the robot's camera (a stand-in RTDE receive interface and a frame
stream) give the loop the same views and the same registration; the loop's order of moves and
captures; bad input refused with one line."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from rehablfd.backends.ur5e import wrist_camera as live
from rehablfd.backends.ur5e.conversions import ur_from_pose
from rehablfd.errors import HardwareError, RehabError
from rehablfd.geometry import frames
from rehablfd.perception.frames_io import Intrinsics, RGBDFrame
from rehablfd.registration import views
from rehablfd.registration.camera import CapturedView
from rehablfd.registration.charuco import BoardSpec
from rehablfd.registration.handeye import HandEye

#: the flange pose read back through the controller's TCP offset [m]
POSE_ATOL_M = 1e-9
SMALL = Intrinsics(64, 48, 50.0, 50.0, 31.5, 23.5)


class FakeReceive:
    """RTDE's receive interface: reports the TCP pose of the flange pose it is told."""

    def __init__(self, T_flange_tcp: np.ndarray) -> None:
        self.T_flange_tcp = T_flange_tcp
        self.T_base_flange = np.eye(4)
        self.reads = 0

    def getActualTCPPose(self) -> list[float]:
        self.reads += 1
        return ur_from_pose(*frames.to_pose(self.T_base_flange @ self.T_flange_tcp))


def _frame(i: int, intr: Intrinsics = SMALL) -> RGBDFrame:
    color = np.full((intr.height, intr.width, 3), i % 256, np.uint8)
    return RGBDFrame(
        index=i,
        timestamp=float(i),
        color=color,
        depth=np.ones((intr.height, intr.width), np.float32),
    )


class ScriptedCamera:
    """A camera stand-in that records what the loop asks of it."""

    def __init__(self, intr: Intrinsics = SMALL) -> None:
        self.intrinsics = intr
        self.calls: list[str] = []

    def move_to_view(self, index: int, count: int, what: str) -> None:
        self.calls.append(f"move {index}/{count}")

    def capture(self) -> CapturedView:
        self.calls.append("capture")
        return CapturedView(np.eye(4), _frame(len(self.calls)), self.intrinsics)


def test_the_loop_moves_then_captures_each_view() -> None:
    cam, said = ScriptedCamera(), []
    out = views.capture_views(cam, 3, said.append)
    assert cam.calls == ["move 0/3", "capture", "move 1/3", "capture", "move 2/3", "capture"]
    assert len(out) == 3 and said == ["view 1: captured", "view 2: captured", "view 3: captured"]
    with pytest.raises(RehabError, match="views: expected >= 1"):
        views.capture_views(cam, 0)


def test_robot_camera_asks_settles_then_reads_the_pose() -> None:
    tcp = frames.from_pose([0.0, 0.0, 0.1], [np.cos(0.3), np.sin(0.3), 0.0, 0.0])
    rx = FakeReceive(tcp)
    poses = [frames.from_pose([0.3, -0.2, 0.5 + 0.1 * k], [0.5, 0.5, -0.5, 0.5]) for k in range(2)]

    def stream():  # type: ignore[no-untyped-def]
        for k, t in enumerate(poses):
            rx.T_base_flange = t
            for j in range(live.SETTLE_FRAMES):
                yield _frame(10 * k + j)

    asked: list[str] = []
    cam = live.RobotWristCamera(rx, stream(), SMALL, tcp, asked.append)
    out = views.capture_views(cam, 2, what="the board")
    assert asked == [
        f"view {k}/2: bring the wrist camera to a pose that sees the board, then press Enter "
        for k in (1, 2)
    ]
    assert [v.frame.index for v in out] == [
        live.SETTLE_FRAMES - 1,
        10 + live.SETTLE_FRAMES - 1,
    ]  # the newest
    for v, t in zip(out, poses):
        np.testing.assert_allclose(v.T_base_flange, t, atol=POSE_ATOL_M)
        assert v.intrinsics == SMALL
    with pytest.raises(HardwareError, match="frame stream ended"):
        cam.capture()


def test_views_of_another_image_size_are_refused() -> None:
    he = HandEye(np.eye(4), Intrinsics(640, 480, 615.0, 615.0, 319.5, 239.5), 0.0, 0.0, 3)
    captured = views.capture_views(ScriptedCamera(), 2)
    with pytest.raises(
        RehabError,
        match="view 1: the camera streams 64x48, the hand-eye calibration is for 640x480",
    ):
        views.register_from_views(captured, he, "right")
    mixed = [*captured, CapturedView(np.eye(4), _frame(0, he.intrinsics), he.intrinsics)]
    with pytest.raises(
        RehabError, match="view 3: the camera streams 640x480, the first view was 64x48"
    ):
        views.calibrate_from_views(mixed, BoardSpec())


@pytest.mark.sim
def test_sim_and_robot_cameras_give_the_loop_the_same_views() -> None:
    """The simulated camera, and the robot's camera fed the same renders through a stand-in RTDE
    receive interface (a 10 cm TCP offset on the controller), give the loop the same views; the
    registration of each is the same."""
    from rehablfd.sim.cameras.wrist.calibration import SIM_T_FLANGE_WRIST_CAM
    from rehablfd.sim.cameras.wrist.camera import SimWristCamera
    from rehablfd.sim.cameras.wrist.patient import patient_scene
    from rehablfd.sim.cameras.wrist.register import calibrate_sim_hand_eye, viewing_poses
    from rehablfd.sim.cameras.wrist.scene import WristCameraRenderer
    from rehablfd.sim.patient import PatientSpec
    from rehablfd.sim.scene import SimConfig
    from rehablfd.sim.world import SimWorld

    world = SimWorld(PatientSpec(limb_length=0.58), SimConfig(visual_meshes=False))
    world.reset()
    he = calibrate_sim_hand_eye(world)
    poses = viewing_poses(world, 2, 0)
    with SimWristCamera(world, poses, he.intrinsics, seed=3) as cam:
        sim_views = views.capture_views(cam, len(poses))

    tcp = frames.from_pose([0.0, 0.0, 0.1], [1.0, 0.0, 0.0, 0.0])
    rx = FakeReceive(tcp)
    T_base_world = frames.invert(np.asarray(world.T_world_base, float))
    with WristCameraRenderer(patient_scene(world), he.intrinsics, seed=3) as r:

        def stream() -> Any:
            for t in poses:
                rx.T_base_flange = T_base_world @ t @ frames.invert(SIM_T_FLANGE_WRIST_CAM)
                frame = r.render(t)
                for _ in range(live.SETTLE_FRAMES):
                    yield frame

        robot_views = views.capture_views(
            live.RobotWristCamera(rx, stream(), he.intrinsics, tcp, lambda _: ""), len(poses)
        )
    assert rx.reads == len(poses)
    for a, b in zip(sim_views, robot_views, strict=True):
        np.testing.assert_array_equal(a.frame.color, b.frame.color)
        np.testing.assert_array_equal(a.frame.depth, b.frame.depth)
        np.testing.assert_allclose(a.T_base_flange, b.T_base_flange, atol=POSE_ATOL_M)
        assert a.intrinsics == b.intrinsics == he.intrinsics
    reg_sim = views.register_from_views(sim_views, he, "right")
    reg_robot = views.register_from_views(robot_views, he, "right")
    assert reg_sim.n_views == reg_robot.n_views >= 1
    np.testing.assert_allclose(reg_sim.T_base_body, reg_robot.T_base_body, atol=POSE_ATOL_M)
    np.testing.assert_allclose(reg_sim.T_base_grasp, reg_robot.T_base_grasp, atol=POSE_ATOL_M)
    assert reg_sim.limb_length_m == pytest.approx(reg_robot.limb_length_m, abs=POSE_ATOL_M)
