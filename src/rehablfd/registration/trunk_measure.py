"""The trunk watch's per-frame measurement of the patient's trunk from a wrist-camera view."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rehablfd.perception.frames_io import RGBDFrame
from rehablfd.registration.handeye import HandEye
from rehablfd.registration.people import StillImagePose
from rehablfd.registration.skeleton import ViewRejected

Array = NDArray[np.float64]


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

    def __init__(
        self, hand_eye: HandEye, arm: str, make_detector: Callable[[], Any] = StillImagePose
    ) -> None:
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
