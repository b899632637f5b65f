"""Registration on the hardware: the UR5e's reported pose + the live RealSense on its wrist.

The command never moves the robot: between views the operator brings the camera to a viewing
pose (freedrive or the teach pendant) and presses Enter; the flange pose is read through RTDE's
*receive* interface only (``getActualTCPPose``: the TCP set on the controller, mapped back to
the flange with ``T_flange_tcp``, identity when the controller's TCP is the flange), and the
camera's newest frame is taken after :data:`SETTLE_FRAMES` frames (auto-exposure settles).
The same view loop as in simulation (:mod:`rehablfd.registration.views`) turns the views into a
registration: :class:`RobotWristCamera` is the real camera behind its protocol.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rehablfd.errors import HardwareError
from rehablfd.geometry import frames
from rehablfd.perception.frames_io import Intrinsics, RGBDFrame
from rehablfd.registration.camera import CapturedView
from rehablfd.registration.handeye import HandEye
from rehablfd.registration.people import StillImagePose
from rehablfd.registration.skeleton import ViewRejected

Array = NDArray[np.float64]
Ask = Callable[[str], str]
#: frames skipped after each Enter before the one used
SETTLE_FRAMES = 5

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


class RobotWristCamera:
    """The RealSense on the UR5e's wrist behind :class:`~rehablfd.registration.camera.WristCamera`.

    :meth:`move_to_view` asks the operator to bring the camera to a pose that sees the target and
    to press Enter (freedrive or the teach pendant: nothing here moves the robot); :meth:`capture`
    takes the newest of :data:`SETTLE_FRAMES` frames (auto-exposure settles), then reads the flange
    pose through RTDE's receive interface (:func:`flange_pose`).

    Args:
        receive: RTDE's receive interface (:func:`connect_receive`).
        stream: the camera's frames (``iter(LiveRealSense(...))``).
        intrinsics: the stream's intrinsics.
        T_flange_tcp: the TCP set on the controller, in the flange frame (4, 4) [m].
        ask: shows a prompt and waits for Enter (``input``).
    """

    def __init__(self, receive: Any, stream: Iterator[RGBDFrame], intrinsics: Intrinsics, T_flange_tcp: Array,
                 ask: Ask) -> None:
        self._receive = receive
        self._stream = stream
        self._intrinsics = intrinsics
        self._T_flange_tcp = np.asarray(T_flange_tcp, float)
        self._ask = ask

    @property
    def intrinsics(self) -> Intrinsics:
        return self._intrinsics

    def move_to_view(self, index: int, count: int, what: str) -> None:
        self._ask(f"view {index + 1}/{count}: bring the wrist camera to a pose that sees {what}, then press Enter ")

    def capture(self) -> CapturedView:
        try:
            for _ in range(SETTLE_FRAMES - 1):
                next(self._stream)
            frame = next(self._stream)
        except StopIteration:
            raise HardwareError("the wrist camera's frame stream ended") from None
        return CapturedView(flange_pose(self._receive, self._T_flange_tcp), frame, self._intrinsics)


class LiveTrunkMeasure:
    """The trunk watch's per-frame measurement, on the robot (``registration.watch_thread``) and in
    simulation (:class:`rehablfd.sim.cameras.wrist.watch.SimTrunkCamera`):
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
