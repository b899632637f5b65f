"""What the emulated patient knows of the exercise: where along the path the handle is.

In ``rehab simulate`` the runtime tells the simulated patient the path's tangent and the
progress from the controller's own state (experiments/recording.py). Over RTDE the emulator
sees only the robot, so :class:`ExerciseView` infers them from the TCP: the progress from the
nearest point of the exercise's path, searched forward from the last one (an out-and-back path
passes every point twice), a new repetition once the path's end was reached and the arm has
stopped, and the tangent there, or the direction the hand is being moved in where that points
against it (the nearest point lags at the turning point of an out-and-back path; measured: the
patient kept pushing outwards there, -10 N along the path, and the assisted session stalled). :class:`WhileCommanded` makes the patient relax whenever the arm is not
commanded (the F/T zeroing and the rest checks of ``rehab run``). This is the emulator's stand-in for a patient who was shown the exercise;
it lags the controller's phase by the tracking error and is blind to a reversal (the patient
keeps pushing along the forward tangent, as the scenario behaviours do in ``rehab simulate``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rehablfd.geometry import frames
from rehablfd.sim.behaviours import NO_EFFECT

Array = NDArray[np.float64]

#: samples of the path
SAMPLES = 400
#: how far ahead the nearest point is searched, as a share of the samples
WINDOW = 0.08
#: TCP speed below which the arm counts as stopped for a new repetition [m/s]
STILL_SPEED = 0.003
#: the direction of motion is low-passed with this time constant [s] ...
DIRECTION_TAU_S = 0.05
#: ... and followed (where it opposes the path's tangent) above this speed [m/s]
MOVING_SPEED = 0.004


class ExerciseView:
    """The per-period hook of :class:`~rehablfd.backends.ur5e.emulator.EmulatedController`.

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
        #: world time [s] when the arm started being commanded (None while it is not)
        self.motion_start: float | None = None
        self.R_world_base = np.asarray(T_world_base, dtype=float)[:3, :3]
        self._v_smooth = np.zeros(3)
        #: unit direction the patient pushes along, world frame (zero while the arm is not commanded)
        self.direction = np.zeros(3)
        self._along_motion = False
        self._motion_direction = np.zeros(3)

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
        if self._reached_end and not (controller.program is not None and controller.program.speeding):
            self.index, self._reached_end = 0, False  # the arm was stopped at the end: next repetition
            self.repetition += 1
        moving = controller.program is not None and controller.program.speeding
        if moving and self.motion_start is None:
            self.motion_start = float(world.time)
        elif not moving:
            self.motion_start = None
        # the path's tangent at the nearest point, or the direction the hand is being moved in
        # (low-passed) where the two disagree: past the turning point of an out-and-back path the
        # nearest point lags behind
        v = self.R_world_base @ np.asarray(world.tcp_twist_base()[:3], dtype=float)
        k = controller.period / (controller.period + DIRECTION_TAU_S)
        self._v_smooth = (1.0 - k) * self._v_smooth + k * v
        speed = float(np.linalg.norm(self._v_smooth))
        tangent = self.tangents_world[self.index]
        if speed > MOVING_SPEED:
            self._along_motion = float(self._v_smooth @ tangent) < 0.0
            if self._along_motion:
                self._motion_direction = self._v_smooth / speed
        if self._along_motion:  # past the turning point: along the motion (kept when it slows)
            tangent = self._motion_direction
        if not moving:
            self._along_motion = False
        self.direction = tangent if moving else np.zeros(3)
        world.set_behaviour_context(self.direction, self.progress, self.repetition)


@dataclass(frozen=True)
class WhileCommanded:
    """A patient behaviour that acts only while the arm is commanded, its clock starting then.

    The patient relaxes while ``rehab run`` zeroes the F/T sensor and checks the force at rest,
    and starts (with the behaviour's own onset ramp) when the motion starts, as the scenario
    behaviours do from the reset in ``rehab simulate``.
    """

    inner: Any
    view: ExerciseView

    def effect(self, ctx: Any) -> Any:
        start = self.view.motion_start
        if start is None:
            return NO_EFFECT
        return self.inner.effect(replace(ctx, t=ctx.t - start))
