"""What the emulated patient knows of the exercise: where along the path the handle is.

In ``rehab simulate`` the runtime tells the simulated patient the path's tangent and the
progress from the controller's own state (experiments/recording.py). Over RTDE the emulator
sees only the robot, so :class:`ExerciseView` infers them from the TCP: the nearest point of
the exercise's path, searched forward from the last one (an out-and-back path passes every
point twice), the tangent there, and a new repetition once the path's end was reached and the
arm has stopped. This is the emulator's stand-in for a patient who was shown the exercise;
it lags the controller's phase by the tracking error and is blind to a reversal (the patient
keeps pushing along the forward tangent, as the scenario behaviours do in ``rehab simulate``).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rehablfd.geometry import frames

Array = NDArray[np.float64]

#: samples of the path
SAMPLES = 400
#: how far ahead the nearest point is searched, as a share of the samples
WINDOW = 0.08
#: TCP speed below which the arm counts as stopped for a new repetition [m/s]
STILL_SPEED = 0.003


class ExerciseView:
    """The per-period hook of :class:`~rehablfd.backends.ur5e_emulator.EmulatedController`.

    Args:
        path: the exercise's :class:`~rehablfd.learning.reference.ReferencePath`, body frame,
            scaled to the patient.
        T_base_body: (4, 4) the patient's true body frame in the robot base frame.
        T_world_base: (4, 4) the robot base in the MuJoCo world.
    """

    def __init__(self, path: Any, T_base_body: ArrayLike, T_world_base: ArrayLike) -> None:
        s_start, s_end = float(path.s_start), float(path.s_end)
        phases = np.exp(np.linspace(math.log(s_start), math.log(s_end), SAMPLES))
        samples = path.sample_many(phases)
        T_bb = np.asarray(T_base_body, dtype=float)
        self.positions_base = frames.apply(T_bb, samples.positions)
        tangent = np.gradient(samples.positions, axis=0)
        norm = np.linalg.norm(tangent, axis=1, keepdims=True)
        tangent = np.where(norm > 1e-12, tangent / np.maximum(norm, 1e-12), 0.0)
        R_world_body = np.asarray(T_world_base, dtype=float)[:3, :3] @ T_bb[:3, :3]
        self.tangents_world = tangent @ R_world_body.T
        self.index = 0
        self.repetition = 0
        self._reached_end = False

    @property
    def progress(self) -> float:
        return self.index / (SAMPLES - 1)

    def __call__(self, controller: Any) -> None:
        world = controller.backend.world
        p, _ = world.tcp_pose_base()
        hi = min(SAMPLES, self.index + max(2, int(WINDOW * SAMPLES)))
        d = np.linalg.norm(self.positions_base[self.index : hi] - np.asarray(p), axis=1)
        self.index += int(np.argmin(d))
        if self.index >= SAMPLES - 2:
            self._reached_end = True
        if self._reached_end and float(np.linalg.norm(world.tcp_twist_base()[:3])) < STILL_SPEED:
            self.index, self._reached_end = 0, False
            self.repetition += 1
        world.set_behaviour_context(self.tangents_world[self.index], self.progress, self.repetition)
