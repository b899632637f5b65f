"""Analytic reference paths, a table corridor and a kinematic closed loop for the control tests.

Paths are built directly as :class:`ReferencePath` tables from analytic curves, so the tests do
not depend on the DMP. The closed loop integrates the commanded twist exactly (a robot that
tracks velocity perfectly), which is what the retrace and pace-invariance properties are about.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from rehablfd.control import (
    Command,
    ControllerParams,
    ControllerState,
    Event,
    Measurement,
    StepResult,
    initial_state,
    step,
)
from rehablfd.geometry import quaternion as quat
from rehablfd.learning.reference import ReferencePath

DT = 0.002  # [s] the 500 Hz period
ALPHA_S = 3.0  # canonical decay of the test paths: s_end = exp(-ALPHA_S)
S_END = float(np.exp(-ALPHA_S))


def _phases(n: int) -> np.ndarray:
    return np.linspace(1.0, S_END, n)


def line_path(length: float = 0.3, n: int = 400) -> ReferencePath:
    """Straight line along +x, uniform in the phase (constant ``dp/ds``, so not at rest at the
    ends: the braking envelope matters), constant orientation."""
    s = _phases(n)
    u = (1.0 - s) / (1.0 - S_END)
    pos = np.c_[length * u, np.zeros(n), np.zeros(n)]
    return ReferencePath(s, pos, np.tile([1.0, 0.0, 0.0, 0.0], (n, 1)))


def _min_jerk(u: np.ndarray) -> np.ndarray:
    return 10 * u**3 - 15 * u**4 + 6 * u**5


def arc_path(radius: float = 0.35, angle: float = np.pi / 2, n: int = 1500) -> ReferencePath:
    """Circular arc in the x-y plane travelled with a minimum-jerk profile in time
    (``s = exp(-3 t/τ)``), so the path starts and ends at rest like a DMP; the orientation turns
    with the arc about z."""
    s = _phases(n)
    t = -np.log(s) / 3.0
    th = angle * _min_jerk(t)
    pos = np.c_[radius * np.cos(th), radius * np.sin(th), np.zeros(n)]
    q = quat.from_rotvec(np.c_[np.zeros(n), np.zeros(n), th])
    return ReferencePath(s, pos, q)


def helix_path(
    radius: float = 0.15, pitch: float = 0.2, turns: float = 1.0, n: int = 2000
) -> ReferencePath:
    """Helix about z with a minimum-jerk profile; the orientation rotates about a tilted axis."""
    s = _phases(n)
    t = -np.log(s) / 3.0
    th = 2 * np.pi * turns * _min_jerk(t)
    pos = np.c_[radius * np.cos(th), radius * np.sin(th), pitch * th / (2 * np.pi)]
    axis = np.array([0.3, -0.2, 1.0]) / np.linalg.norm([0.3, -0.2, 1.0])
    q = quat.from_rotvec(np.outer(0.6 * _min_jerk(t), axis))
    return ReferencePath(s, pos, q)


PATHS: dict[str, Callable[[], ReferencePath]] = {
    "line": line_path,
    "arc": arc_path,
    "helix": helix_path,
}


@dataclass(frozen=True)
class TableCorridor:
    """A corridor from a table over the phase (linear interpolation), constant by default."""

    lower: float = 0.0
    upper: float = 20.0
    phases: tuple[float, ...] = ()
    uppers: tuple[float, ...] = ()

    def limits(self, s: float) -> tuple[float, float]:
        if self.phases:
            return self.lower, float(np.interp(s, self.phases, self.uppers))
        return self.lower, self.upper


@dataclass
class Robot:
    """A TCP that integrates the commanded twist exactly (perfect velocity tracking)."""

    position: np.ndarray
    quaternion: np.ndarray
    t: float = 0.0

    def apply(self, command: Command, dt: float = DT) -> None:
        self.position = self.position + command.linear * dt
        dq = quat.from_rotvec(command.angular * dt)
        self.quaternion = quat.normalize(quat.multiply(dq, self.quaternion))
        self.t += dt

    def measure(self, force: np.ndarray | tuple[float, float, float]) -> Measurement:
        return Measurement(
            self.t, self.position.copy(), self.quaternion.copy(), np.asarray(force, float)
        )


ForceFn = Callable[[int, ControllerState, Robot], np.ndarray]


@dataclass
class Run:
    """Everything a closed-loop run produced, one entry per step."""

    results: list[StepResult] = field(default_factory=list)
    positions: list[np.ndarray] = field(default_factory=list)  # robot position before each step
    events: list[Event] = field(default_factory=list)

    @property
    def states(self) -> list[ControllerState]:
        return [r.state for r in self.results]

    def linear(self) -> np.ndarray:
        return np.array([r.command.linear for r in self.results])

    def angular(self) -> np.ndarray:
        return np.array([r.command.angular for r in self.results])

    def phases(self) -> np.ndarray:
        return np.array([r.state.s for r in self.results])

    def kinds(self) -> list[str]:
        return [e.kind.value for e in self.events]


def tangential(state: ControllerState, magnitude: float) -> np.ndarray:
    """A force of ``magnitude`` [N] along the current forward tangent."""
    return magnitude * np.asarray(state.tangent)


def closed_loop(
    path: ReferencePath,
    params: ControllerParams,
    force: ForceFn,
    n_steps: int,
    corridor: TableCorridor | None = None,
    stop_on_finish: bool = True,
) -> tuple[Run, Robot]:
    """Run the step against the kinematic robot for ``n_steps`` (or until FINISHED/HALTED)."""
    start = path.sample(path.s_start)
    robot = Robot(start.position.copy(), start.quaternion.copy())
    state = initial_state(path, 0.0)
    run = Run()
    for k in range(n_steps):
        run.positions.append(robot.position.copy())
        result = step(state, robot.measure(force(k, state, robot)), params, path, corridor, DT)
        run.results.append(result)
        run.events.extend(result.events)
        state = result.state
        robot.apply(result.command)
        if stop_on_finish and state.mode.value in ("finished", "halted"):
            break
    return run, robot
