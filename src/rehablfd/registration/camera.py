"""The wrist camera as the registration sees it: one small protocol for the robot's and the simulator's.

A :class:`WristCamera` is brought to a viewing pose (:meth:`~WristCamera.move_to_view`) and then
captures a :class:`CapturedView`: an RGB-D frame, the intrinsics it was taken with and the flange
pose ``T_base_flange`` the robot was at. The view loop (:mod:`rehablfd.registration.views`) takes
any camera that has these two methods:

* on the robot, :class:`rehablfd.backends.ur5e.wrist_camera.RobotWristCamera`: the operator brings the camera
  to the pose and presses Enter (the command never moves the robot); the pose is read through RTDE;
* in simulation, :class:`rehablfd.sim.cameras.wrist.camera.SimWristCamera`: planned viewing poses,
  rendered, the flange pose following through the true camera mount.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np
from numpy.typing import NDArray

from rehablfd.perception.frames_io import Intrinsics, RGBDFrame

Array = NDArray[np.float64]


@dataclass(frozen=True, eq=False)
class CapturedView:
    """One view: the flange pose (4, 4) [m] at which ``frame`` was taken, and the camera's intrinsics."""

    T_base_flange: Array
    frame: RGBDFrame
    intrinsics: Intrinsics


class WristCamera(Protocol):
    """A camera on the robot's wrist that the view loop drives."""

    @property
    def intrinsics(self) -> Intrinsics: ...

    def move_to_view(self, index: int, count: int, what: str) -> None:
        """Bring the camera to the viewing pose of view ``index`` (0-based) of ``count``, one that
        sees ``what``."""
        ...

    def capture(self) -> CapturedView:
        """The frame at the current pose, with the flange pose it was taken at."""
        ...
