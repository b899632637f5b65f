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
from rehablfd.registration.people import StillImagePose
from rehablfd.registration.skeleton import ViewRejected, measure_trunk
from rehablfd.sim.cameras.wrist.patient import patient_scene
from rehablfd.sim.cameras.wrist.register import viewing_poses
from rehablfd.sim.cameras.wrist.scene import HandleInScene, SceneContent, WristCameraRenderer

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
    handle = None if content.handle is None else HandleInScene(content.handle.markers,
                                                               T_world_moved @ content.handle.T_world_grasp)
    return replace(content, parts=parts, handle=handle)


@dataclass
class SimTrunkCamera:
    """``measure(t) -> T_base_body or None``: renders the (moved) patient and measures its trunk.

    The measurement maps through the calibrated mount: ``T_base_cam = T_base_flange X`` with the
    flange at the pose that puts the true camera at the frontal viewpoint.
    """

    world: Any
    hand_eye: HandEye
    motion: Motion | None = None
    seed: int = 0

    def __post_init__(self) -> None:
        from rehablfd.sim.cameras.wrist.calibration import SIM_T_FLANGE_WRIST_CAM

        self._T_world_cam = viewing_poses(self.world, 2, self.seed)[1]
        T_base_world = frames.invert(np.asarray(self.world.T_world_base, float))
        self._T_base_cam_est = (T_base_world @ self._T_world_cam @ frames.invert(SIM_T_FLANGE_WRIST_CAM)
                                @ self.hand_eye.T_flange_wrist_cam)
        self._detector = StillImagePose()

    def __call__(self, t: float) -> Array | None:
        content = patient_scene(self.world, markers=False)
        if self.motion is not None:
            content = moved_scene(content, self.motion(t))
        with WristCameraRenderer(content, self.hand_eye.intrinsics, seed=self.seed) as cam:
            frame = cam.render(self._T_world_cam)
        try:
            m = measure_trunk(frame, self.hand_eye.intrinsics, str(self.world.patient.arm), self._detector)
        except ViewRejected:
            return None
        T = self._T_base_cam_est @ m.T_cam_body
        # the same gravity-up trunk axis as the registration (rehablfd.registration.fusion)
        from rehablfd.registration.fusion import _gravity_up

        T[:3, :3] = _gravity_up(T[:3, 0])
        return T

    def close(self) -> None:
        self._detector.close()
