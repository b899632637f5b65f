"""The simulated wrist camera behind :class:`rehablfd.registration.camera.WristCamera`.

:class:`SimWristCamera` renders a fixed :class:`~rehablfd.sim.cameras.wrist.scene.SceneContent`
(by default the world's patient, :func:`~rehablfd.sim.cameras.wrist.patient.patient_scene`) from
planned viewing poses ``T_world_cams``: :meth:`~SimWristCamera.move_to_view` goes to the pose of
that view, :meth:`~SimWristCamera.capture` renders it. The flange pose it reports follows from the
camera's pose through the *true* mount (:data:`~rehablfd.sim.cameras.wrist.calibration.SIM_T_FLANGE_WRIST_CAM`),
as the robot would report it; the registration maps back through the *calibrated* mount, so the
hand-eye error propagates as on a real robot. The simulated robot is not moved.
"""

from __future__ import annotations

from typing import Any, Self

import numpy as np
from numpy.typing import NDArray

from rehablfd.errors import ParameterError
from rehablfd.geometry import frames
from rehablfd.perception.frames_io import Intrinsics
from rehablfd.registration.camera import CapturedView
from rehablfd.sim.cameras.wrist.calibration import SIM_T_FLANGE_WRIST_CAM
from rehablfd.sim.cameras.wrist.patient import patient_scene
from rehablfd.sim.cameras.wrist.scene import SceneContent, WristCameraRenderer

Array = NDArray[np.float64]


class SimWristCamera:
    """The wrist camera of ``world`` (a :class:`rehablfd.sim.world.SimWorld`) at the poses
    ``T_world_cams`` (each (4, 4), OpenCV axes, world frame [m]); a context manager.

    Args:
        world: gives the robot's base and, without ``content``, the patient.
        T_world_cams: one camera pose per view, in the order of the views.
        intrinsics: the simulated camera's (the hand-eye calibration's).
        content: what is rendered; None: ``patient_scene(world, markers=..., second_person=...)``.
        seed: the depth noise's random generator.
    """

    def __init__(
        self,
        world: Any,
        T_world_cams: list[Array],
        intrinsics: Intrinsics,
        *,
        content: SceneContent | None = None,
        markers: bool = True,
        second_person: bool = False,
        seed: int = 0,
    ) -> None:
        if not T_world_cams:
            raise ParameterError("SimWristCamera: no viewing poses")
        self._T_world_cams = [
            frames.check_transform(t, "T_world_cam", tol=1e-5) for t in T_world_cams
        ]
        self._T_base_world = frames.invert(np.asarray(world.T_world_base, float))
        if content is None:
            content = patient_scene(world, markers=markers, second_person=second_person)
        self._renderer = WristCameraRenderer(content, intrinsics, seed=seed)
        self._intrinsics = intrinsics
        self._view = 0

    @property
    def intrinsics(self) -> Intrinsics:
        return self._intrinsics

    def move_to_view(self, index: int, count: int, what: str) -> None:
        """Go to the planned pose of view ``index`` (``count`` and ``what`` are the operator's on the robot)."""
        if not 0 <= index < len(self._T_world_cams):
            raise ParameterError(
                f"SimWristCamera: view {index + 1} asked, {len(self._T_world_cams)} poses planned"
            )
        self._view = index

    def T_base_flange(self, index: int) -> Array:
        """The flange pose at which the true camera stands at view ``index``'s pose."""
        return (
            self._T_base_world @ self._T_world_cams[index] @ frames.invert(SIM_T_FLANGE_WRIST_CAM)
        )

    def capture(self) -> CapturedView:
        frame = self._renderer.render(self._T_world_cams[self._view])
        return CapturedView(self.T_base_flange(self._view), frame, self._intrinsics)

    def close(self) -> None:
        self._renderer.close()

    def __enter__(self) -> Self:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
