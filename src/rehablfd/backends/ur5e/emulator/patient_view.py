"""What the emulated patient knows of the exercise: where along the path the handle is.

In ``rehab simulate`` the runtime tells the simulated patient the path's forward tangent and the
progress from the controller's own state (experiments/recording.py). Over RTDE the emulator sees
only the robot, so :class:`ExerciseView` infers them from the TCP and the ``speedL`` command being
executed: while the arm is commanded, the nearest point of the exercise's path a short stretch of
path ahead of the last one (an out-and-back path passes every point twice) whose tangent agrees
with the direction the robot drives the hand in, and the path's tangent there; a new repetition
when the arm is stopped past :data:`REPETITION_END`. The direction matters at the turning point
of an out-and-back path, where the hand, lagging its reference and cutting the corner, stays
nearer the outward branch than the return. The patient pushes along the path there, never along the command (the
command's wall component would feed the patient's own sideways force back).

:class:`WhileCommanded` makes the patient relax whenever the arm is not commanded (the F/T
zeroing and the rest checks of ``rehab run``). This is the emulator's stand-in for a patient who
was shown the exercise and feels where the robot takes the hand. Unlike ``rehab simulate``'s
patient it follows a reversal of the robot near a turning point as the turn (both go back along
the same stretch of path); elsewhere a reversal leaves it pushing along the forward tangent, as
in ``rehab simulate``.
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

#: samples of the path, uniform in progress
SAMPLES = 400
#: how far along the path ahead of the last point the nearest point is searched [m]: farther
#: than the hand lags behind its reference at a turning point, so that the return branch is
#: within reach there (docs/robot.md), and short enough that elsewhere it is not (a reversal
#: of the robot mid-way is not taken for the turn)
ARC_WINDOW_M = 0.06
#: ... and at least this many samples (where the path is slow)
MIN_WINDOW = 3
#: commanded speed above which its direction picks the branch of the path [m/s]
COMMAND_SPEED = 0.002
#: the arm stopped at this progress or beyond ends a repetition (the hand, lagging its
#: reference, stops short of the path's end)
REPETITION_END = 0.8


class ExerciseView:
    """The per-period hook of :class:`~rehablfd.backends.ur5e.emulator.EmulatedController`.

    Each period: the nearest point of the path within :data:`ARC_WINDOW_M` of path ahead of the
    last one, among the points whose tangent agrees with the direction the robot drives the hand
    in (the linear part of the ``speedL`` command being executed, when faster than
    :data:`COMMAND_SPEED`; the nearest point of all when none agrees or the command is slower);
    the patient's push direction is the path's forward tangent there, as ``rehab simulate``'s
    patient pushes along the controller's ``u_t``.

    Args:
        path: the exercise's :class:`~rehablfd.learning.reference.ReferencePath`, body frame,
            scaled to the patient.
        T_base_body: (4, 4) the patient's true body frame in the robot base frame.
        T_world_base: (4, 4) the robot base in the MuJoCo world.
    """

    def __init__(self, path: Any, T_base_body: ArrayLike, T_world_base: ArrayLike) -> None:
        s_start, s_end = float(path.s_start), float(path.s_end)
        phases = np.exp(
            np.linspace(math.log(s_start), math.log(s_end), SAMPLES)
        )  # uniform in progress
        samples = path.sample_many(phases)
        T_bb = np.asarray(T_base_body, dtype=float)
        self.positions_base = frames.apply(T_bb, samples.positions)
        tangent = np.gradient(samples.positions, axis=0)
        norm = np.linalg.norm(tangent, axis=1, keepdims=True)
        tangent = np.where(norm > 1e-12, tangent / np.maximum(norm, 1e-12), 0.0)
        self.R_world_base = np.asarray(T_world_base, dtype=float)[:3, :3]
        self.tangents_base = tangent @ T_bb[:3, :3].T
        self.tangents_world = self.tangents_base @ self.R_world_base.T
        step = np.linalg.norm(np.diff(self.positions_base, axis=0), axis=1)
        self.arc_m = np.concatenate([[0.0], np.cumsum(step)])
        self.index = 0
        self.repetition = 0
        #: world time [s] when the arm started being commanded (None while it is not)
        self.motion_start: float | None = None
        #: unit direction the patient pushes along, world frame (zero while the arm is not commanded)
        self.direction = np.zeros(3)

    @property
    def progress(self) -> float:
        return self.index / (SAMPLES - 1)

    def locate(self, p_base: ArrayLike, command_base: ArrayLike | None) -> int:
        """The path index the hand at ``p_base`` [m] is at, searched ahead of the last one (see the
        class docstring); ``command_base``: the commanded linear velocity [m/s], or None."""
        i0 = self.index
        hi = int(np.searchsorted(self.arc_m, self.arc_m[i0] + ARC_WINDOW_M, side="right"))
        hi = min(SAMPLES, max(hi, i0 + MIN_WINDOW))
        d = np.linalg.norm(self.positions_base[i0:hi] - np.asarray(p_base, dtype=float), axis=1)
        if command_base is not None:
            v = np.asarray(command_base, dtype=float)
            if float(np.linalg.norm(v)) > COMMAND_SPEED:
                agrees = self.tangents_base[i0:hi] @ v > 0.0
                if agrees.any():
                    d = np.where(agrees, d, np.inf)
        return i0 + int(np.argmin(d))

    def __call__(self, controller: Any) -> None:
        world = controller.backend.world
        moving = controller.program is not None and controller.program.speeding
        if moving:
            p, _ = world.tcp_pose_base()
            self.index = self.locate(
                p, np.asarray(controller.program.speed_target[:3], dtype=float)
            )
            if self.motion_start is None:
                self.motion_start = float(world.time)
        else:
            self.motion_start = None
            if self.progress >= REPETITION_END:  # the arm was stopped near the end: next repetition
                self.index = 0
                self.repetition += 1
        self.direction = self.tangents_world[self.index].copy() if moving else np.zeros(3)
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
