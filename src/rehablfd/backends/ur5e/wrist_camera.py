"""The wrist camera on the UR5e: the robot's reported pose + the live RealSense on its wrist.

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

from rehablfd.backends.ur5e.config import UrConfig
from rehablfd.backends.ur5e.connect import call_with_deadline, probe_controller
from rehablfd.backends.ur5e.conversions import pose_from_ur
from rehablfd.backends.ur5e.interfaces import ur_rtde_receive
from rehablfd.errors import HardwareError
from rehablfd.geometry import frames
from rehablfd.perception.frames_io import Intrinsics, RGBDFrame
from rehablfd.registration.camera import CapturedView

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
    probe_controller(host, timeout_s, control=False)
    cfg = UrConfig(host=host)
    return call_with_deadline(
        lambda: ur_rtde_receive(cfg), f"RTDEReceiveInterface({host})", timeout_s
    )


def flange_pose(receive: Any, T_flange_tcp: Array) -> Array:
    """``T_base_flange`` from RTDE's ``getActualTCPPose`` (UR pose ``[x, y, z, rx, ry, rz]``)."""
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

    def __init__(
        self,
        receive: Any,
        stream: Iterator[RGBDFrame],
        intrinsics: Intrinsics,
        T_flange_tcp: Array,
        ask: Ask,
    ) -> None:
        self._receive = receive
        self._stream = stream
        self._intrinsics = intrinsics
        self._T_flange_tcp = np.asarray(T_flange_tcp, float)
        self._ask = ask

    @property
    def intrinsics(self) -> Intrinsics:
        return self._intrinsics

    def move_to_view(self, index: int, count: int, what: str) -> None:
        self._ask(
            f"view {index + 1}/{count}: bring the wrist camera to a pose that sees {what}, then press Enter "
        )

    def capture(self) -> CapturedView:
        try:
            for _ in range(SETTLE_FRAMES - 1):
                next(self._stream)
            frame = next(self._stream)
        except StopIteration:
            raise HardwareError("the wrist camera's frame stream ended") from None
        return CapturedView(flange_pose(self._receive, self._T_flange_tcp), frame, self._intrinsics)
