"""The trunk watch in simulation: the wrist camera's view of a patient who turns or slides.

The simulated patient's trunk is fixed to its seat in :class:`rehablfd.sim.world.SimWorld`, so
the movement is **rendered only**: at session time ``t`` the whole rendered patient (humanoid,
arm at the simulator's current joint centres, handle) is moved by ``motion(t)``, a rigid
transform about the point between the hips (world frame), and measured from the frontal
registration viewpoint (:func:`rehablfd.sim.cameras.wrist.register.viewing_poses`, view 1), as if
the camera kept the trunk in view. The exercise itself runs on the unchanged simulator.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rehablfd.geometry import frames
from rehablfd.registration.handeye import HandEye
from rehablfd.registration.trunk_measure import LiveTrunkMeasure
from rehablfd.sim.cameras.wrist.camera import SimWristCamera
from rehablfd.sim.cameras.wrist.patient import patient_scene
from rehablfd.sim.cameras.wrist.register import viewing_poses
from rehablfd.sim.cameras.wrist.scene import HandleInScene, SceneContent

Array = NDArray[np.float64]
Motion = Callable[[float], Array]


def yaw_turn(angle_deg: float, start_s: float, ramp_s: float = 0.5) -> Callable[[Any], Motion]:
    """A motion factory: the trunk turns by ``angle_deg`` about the vertical through the hips,
    ramping linearly from ``start_s`` over ``ramp_s`` [s]."""

    def factory(world: Any) -> Motion:
        pivot = np.asarray(world.patient.trunk_position, float)

        def motion(t: float) -> Array:
            a = np.radians(angle_deg) * float(np.clip((t - start_s) / ramp_s, 0.0, 1.0))
            c, s = np.cos(a), np.sin(a)
            r = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
            return frames.transform(r, pivot - r @ pivot)

        return motion

    return factory


def moved_scene(content: SceneContent, T_world_moved: Array) -> SceneContent:
    """``content`` with every primitive and the handle moved by ``T_world_moved``."""
    r, p = T_world_moved[:3, :3], T_world_moved[:3, 3]
    parts = [replace(q, pos=r @ q.pos + p, rot=r @ q.rot) for q in content.parts]
    handle = (
        None
        if content.handle is None
        else HandleInScene(content.handle.markers, T_world_moved @ content.handle.T_world_grasp)
    )
    return replace(content, parts=parts, handle=handle)


@dataclass
class SimTrunkCamera:
    """``measure(t) -> T_base_body or None``: the (moved) patient seen by the simulated wrist camera
    (:class:`~rehablfd.sim.cameras.wrist.camera.SimWristCamera`) at the frontal viewpoint, measured as
    on the robot (:class:`rehablfd.registration.trunk_measure.LiveTrunkMeasure`: through the calibrated mount).
    """

    world: Any
    hand_eye: HandEye
    motion: Motion | None = None
    seed: int = 0

    def __post_init__(self) -> None:
        self._T_world_cam = viewing_poses(self.world, 2, self.seed)[1]
        self._measure = LiveTrunkMeasure(self.hand_eye, str(self.world.patient.arm))

    def __call__(self, t: float) -> Array | None:
        content = patient_scene(self.world, markers=False)
        if self.motion is not None:
            content = moved_scene(content, self.motion(t))
        with SimWristCamera(
            self.world,
            [self._T_world_cam],
            self.hand_eye.intrinsics,
            content=content,
            seed=self.seed,
        ) as cam:
            cam.move_to_view(0, 1, "the patient's trunk")
            view = cam.capture()
        return self._measure(view.frame, view.T_base_flange)

    def close(self) -> None:
        self._measure.close()
