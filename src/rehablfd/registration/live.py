"""Registration on the hardware: the UR5e's reported pose + the live RealSense on its wrist.

The command never moves the robot: between views the operator brings the camera to a viewing
pose (freedrive or the teach pendant) and presses Enter; the flange pose is read through RTDE's
*receive* interface only (``getActualTCPPose``: the TCP set on the controller, mapped back to
the flange with ``T_flange_tcp``, identity when the controller's TCP is the flange), and the
camera's newest frame is taken after :data:`SETTLE_FRAMES` frames (auto-exposure settles).
The same measurement and fusion code as in simulation turns the views into a registration.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rehablfd.errors import HardwareError
from rehablfd.geometry import frames
from rehablfd.perception.frames_io import RGBDFrame
from rehablfd.registration.charuco import BoardSpec, board_pose
from rehablfd.registration.fusion import CameraRegistration, fuse_views, with_limb_from
from rehablfd.registration.handeye import HandEye, calibrate_hand_eye
from rehablfd.registration.people import StillImagePose
from rehablfd.registration.skeleton import ViewMeasurement, ViewRejected, measure_view

Array = NDArray[np.float64]
Ask = Callable[[str], str]
Say = Callable[[str], None]
#: frames skipped after each Enter before the one used
SETTLE_FRAMES = 5
#: the posture in which the limb length is measured (docs/registration.md, "Clinic workflow")
STANDARD_POSTURE = "elbow at 90 deg, forearm forward, thumb up, the handle on the wrist"
#: what each view should see
VIEW_TARGET = "the patient's whole upper body and the handle (alternate front and side)"


@dataclass(frozen=True, eq=False)
class CapturedView:
    """One view: the flange pose (4, 4) [m] and the frame."""

    T_base_flange: Array
    frame: RGBDFrame


#: deadline for reaching the controller and constructing the receive interface [s]
CONNECT_TIMEOUT_S = 6.0


def connect_receive(host: str, timeout_s: float = CONNECT_TIMEOUT_S) -> Any:
    """RTDE's *receive* interface only (reading poses; the robot cannot be moved through it).

    Raises :class:`HardwareError` naming the host and port when the controller does not answer.
    """
    from rehablfd.backends.ur5e.config import UrConfig
    from rehablfd.backends.ur5e.connect import call_with_deadline, probe_controller
    from rehablfd.backends.ur5e.interfaces import ur_rtde_receive

    probe_controller(host, timeout_s, control=False)
    cfg = UrConfig(host=host)
    return call_with_deadline(lambda: ur_rtde_receive(cfg), f"RTDEReceiveInterface({host})", timeout_s)


def flange_pose(receive: Any, T_flange_tcp: Array) -> Array:
    """``T_base_flange`` from RTDE's ``getActualTCPPose`` (UR pose ``[x, y, z, rx, ry, rz]``)."""
    from rehablfd.backends.ur5e.conversions import pose_from_ur

    try:
        p, q = pose_from_ur(receive.getActualTCPPose())
    except Exception as exc:  # noqa: BLE001 - ur_rtde raises RuntimeError and others
        raise HardwareError(f"cannot read the robot's pose ({exc})") from None
    return frames.from_pose(p, q) @ frames.invert(T_flange_tcp)


def capture_views(receive: Any, camera: Iterator[RGBDFrame], n_views: int, ask: Ask, say: Say,
                  T_flange_tcp: Array, what: str = "the patient") -> list[CapturedView]:
    """``n_views`` (pose, frame) pairs, each after the operator's Enter."""
    out = []
    for i in range(n_views):
        ask(f"view {i + 1}/{n_views}: bring the wrist camera to a pose that sees {what}, then press Enter ")
        frame = None
        for _ in range(SETTLE_FRAMES):
            frame = next(camera)
        assert frame is not None
        out.append(CapturedView(flange_pose(receive, T_flange_tcp), frame))
        say(f"view {i + 1}: captured")
    return out


def calibrate_from_views(views: list[CapturedView], board: BoardSpec, intrinsics: Any, say: Say) -> HandEye:
    """Hand-eye calibration from board views (views without the board are skipped, said)."""
    flanges, cams = [], []
    for i, v in enumerate(views):
        try:
            cams.append(board_pose(v.frame.color, board, intrinsics))
            flanges.append(v.T_base_flange)
        except Exception as exc:  # noqa: BLE001 - a RehabError naming the corners found
            say(f"view {i + 1}: skipped ({exc})")
    return calibrate_hand_eye(flanges, cams, intrinsics)


def register_from_views(views: list[CapturedView], hand_eye: HandEye, arm: str) -> CameraRegistration:
    """Measure every view and fuse them (rejections listed in the result)."""
    measured: list[ViewMeasurement] = []
    used, ids, rejected = [], [], []
    detector = StillImagePose()
    try:
        for i, v in enumerate(views):
            try:
                measured.append(measure_view(v.frame, hand_eye.intrinsics, arm, detector))
                used.append(v.T_base_flange)
                ids.append(i)
            except ViewRejected as exc:
                rejected.append(f"view {i}: {exc}")
    finally:
        detector.close()
    return fuse_views(measured, used, hand_eye.T_flange_wrist_cam, arm, rejected, view_ids=ids,
                      intrinsics=hand_eye.intrinsics)


def capture_two_postures(receive: Any, camera: Iterator[RGBDFrame], n_views: int, ask: Ask, say: Say,
                         T_flange_tcp: Array) -> tuple[list[CapturedView], list[CapturedView]]:
    """The clinic's two-step capture (docs/registration.md): ``n_views`` views with the patient in
    the standard posture (:data:`STANDARD_POSTURE`), then ``n_views`` in the exercise's start
    posture; returns ``(standard, at_start)`` for :func:`register_two_postures`."""
    say(f"step 1/2: ask the patient to hold the standard posture ({STANDARD_POSTURE})")
    standard = capture_views(receive, camera, n_views, ask, say, T_flange_tcp, what=VIEW_TARGET)
    say("step 2/2: ask the patient to take the exercise's start posture and hold it")
    at_start = capture_views(receive, camera, n_views, ask, say, T_flange_tcp, what=VIEW_TARGET)
    return standard, at_start


def register_two_postures(standard: list[CapturedView], at_start: list[CapturedView], hand_eye: HandEye,
                          arm: str) -> CameraRegistration:
    """The limb length from the standard posture's views, the body frame and the handle the robot
    will hold from the start posture's (as ``sim_register.register_for_exercise`` in simulation)."""
    return with_limb_from(register_from_views(at_start, hand_eye, arm),
                          register_from_views(standard, hand_eye, arm))


class LiveTrunkMeasure:
    """The trunk watch's per-frame measurement on the robot (``registration.watch_thread``):
    ``(frame, T_base_flange) -> T_base_body`` through the calibrated mount, or None when the view
    is rejected (trunk not in view, two people, no depth: the wrist camera follows the TCP).

    The same measurement as the registration (:func:`rehablfd.registration.skeleton.measure_trunk`)
    and the same gravity-up trunk axis (:mod:`rehablfd.registration.fusion`). The MediaPipe
    detector is made by :meth:`prepare` or the first call (in the calling thread, the camera
    thread) and closed by :meth:`close`.
    """

    def __init__(self, hand_eye: HandEye, arm: str, make_detector: Callable[[], Any] = StillImagePose) -> None:
        self.hand_eye = hand_eye
        self.arm = arm
        self._make_detector = make_detector
        self._detector: Any = None
        #: the last rejection's reason ("" after a usable view)
        self.last_reason = ""

    def prepare(self) -> None:
        """Make the detector now (loading MediaPipe's model takes seconds: the camera thread
        calls this when it starts, before the exercise, not at the first sample)."""
        if self._detector is None:
            self._detector = self._make_detector()

    def __call__(self, frame: RGBDFrame, T_base_flange: Array) -> Array | None:
        from rehablfd.registration.fusion import _gravity_up
        from rehablfd.registration.skeleton import measure_trunk

        self.prepare()
        try:
            m = measure_trunk(frame, self.hand_eye.intrinsics, self.arm, self._detector)
        except ViewRejected as exc:
            self.last_reason = str(exc)
            return None
        self.last_reason = ""
        T = np.asarray(T_base_flange, float) @ self.hand_eye.T_flange_wrist_cam @ m.T_cam_body
        T[:3, :3] = _gravity_up(T[:3, 0])
        return T

    def close(self) -> None:
        if self._detector is not None:
            self._detector.close()
            self._detector = None
