"""The 500 Hz loop: the only place that knows about clocks, backends and logs.

One loop for every backend (MuJoCo or a real UR5e)::

    reading  = backend.read()                    # base frame
    measured = to_body(reading)                  # through T_body_base (the registration)
    result   = control.step(state, measured, ...)  # pure
    backend.send(to_base(result.command))        # base frame, speedL-like
    sink.append(log row); sink.event(...)        # the twist sent; incremental (≤ 1 s lost on a crash)
    backend.wait_period()                        # sim: physics; robot: RTDE waitPeriod

Every exit path — finished, halted, time limit, operator stop, exception, Ctrl-C — goes through
``backend.stop()`` before the function returns or re-raises. The loop counts overruns: iterations
whose computation (read → send, excluding the backend's own waiting) exceeded the period.
"""

from __future__ import annotations

import gc
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import Protocol

import numpy as np
from numpy.typing import NDArray

from rehablfd.backends.base import Backend, RobotReading
from rehablfd.control.params import ControllerParams
from rehablfd.control.step import CorridorLike, step
from rehablfd.control.types import (
    ControllerState,
    Event,
    Measurement,
    Mode,
    StepResult,
    initial_state,
)
from rehablfd.errors import ParameterError
from rehablfd.geometry import frames
from rehablfd.learning.reference import ReferencePath
from rehablfd.runtime.clock import StepClock
from rehablfd.runtime.convert import BodyFrameConverter
from rehablfd.runtime.log import LOG_COLUMNS, Outcome, log_row

Array = NDArray[np.float64]


class LogSink(Protocol):
    """Where the runtime writes the session as it goes (e.g. :class:`rehablfd.store.writer.SessionWriter`)."""

    def append(self, row: list[float]) -> None: ...

    def event(self, t: float, kind: str, detail: str = "") -> None: ...

    def flush(self) -> None: ...


class StepHook(Protocol):
    """Called after every step (e.g. the simulation updates its patient's behaviour context)."""

    def __call__(self, reading: RobotReading, result: StepResult) -> None: ...


#: polled every step: falsy to go on; a non-empty string stops the session with that reason
#: (e.g. the trunk watch's "trunk moved 6.2 cm ..."), ``True`` with "stopped by the operator"
StopPoll = Callable[[], "str | bool"]
OPERATOR_STOP = "stopped by the operator"


@dataclass(frozen=True)
class SessionSetup:
    """What one session runs.

    Attributes
    ----------
    path
        the reference, body frame, scaled to this patient.
    corridor
        the GMR corridor (``limits(s)``), or None (no corridor supervision).
    params
        controller parameters (mode, gains, limits).
    T_base_body
        the patient's body frame in the robot base frame (registration), (4, 4).
    max_duration_s
        the session stops (outcome ``timeout``) after this long [s].
    settle_after_finish_s
        time spent at the goal after FINISHED before stopping [s].
    frozen_ft_after_s
        a wrench that has not changed in a single digit for this long is a
        frozen F/T sensor: the runtime treats it as a backend fault and the step halts [s].
        None (the default) turns the check off: only for a sensor with noise (MuJoCo's
        F/T model, a real sensor), never for a scripted, noise-free one.
    """

    path: ReferencePath
    corridor: CorridorLike | None
    params: ControllerParams
    T_base_body: Array
    max_duration_s: float = 120.0
    settle_after_finish_s: float = 0.2
    frozen_ft_after_s: float | None = None

    def __post_init__(self) -> None:
        frames.check_transform(self.T_base_body, "T_base_body")
        if not (math.isfinite(self.max_duration_s) and self.max_duration_s > 0):
            raise ParameterError(
                f"max_duration_s: expected a positive duration, got {self.max_duration_s}"
            )
        frozen = self.frozen_ft_after_s
        if frozen is not None and not (math.isfinite(frozen) and 0.0 < frozen <= 1.0):
            raise ParameterError(
                f"frozen_ft_after_s: expected a duration in (0, 1] s or None, got {frozen}"
            )


class FrozenWrenchWatch:
    """Counts consecutive readings whose wrench is identical to the previous one: a sensor with
    noise (≈ 0.8 N per axis in simulation) never repeats a 6-vector exactly, a frozen one does."""

    def __init__(self, after_s: float | None, period: float) -> None:
        self.limit = None if after_s is None else max(1, round(after_s / period))
        self._last: tuple[float, ...] = ()
        self._same = 0

    def fault(self, reading: RobotReading) -> str:
        """A one-line fault once the wrench has repeated for the limit, else ``""``."""
        if self.limit is None:
            return ""
        w = tuple(np.asarray(reading.wrench, dtype=float).reshape(-1).tolist())
        self._same = self._same + 1 if w == self._last else 0
        self._last = w
        if self._same >= self.limit:
            return f"F/T sensor frozen: the same wrench for {self._same + 1} samples"
        return ""


@dataclass
class SessionResult:
    """What happened. ``log`` holds the :data:`~rehablfd.runtime.log.LOG_COLUMNS` as arrays."""

    outcome: Outcome  # completed | halted | timeout | aborted
    halt_reason: str
    events: list[Event]
    log: dict[str, Array]
    steps: int
    overruns: int
    duration_s: float
    compute_us: dict[str, float] = field(default_factory=dict)
    final_state: ControllerState | None = None


def run_session(
    backend: Backend,
    setup: SessionSetup,
    *,
    sink: LogSink | None = None,
    hook: StepHook | None = None,
    should_stop: StopPoll | None = None,
    wall_clock: Callable[[], float] = time.perf_counter,
    initial: ControllerState | None = None,
    approach_only: bool = False,
) -> SessionResult:
    """Run one exercise on a connected backend until it finishes, halts or times out.

    The backend must already be connected and its F/T sensor zeroed. The step's first steps
    bring the TCP to the path's start pose if it is not there (:mod:`rehablfd.control.approach`).
    ``should_stop`` is polled every step (:data:`StopPoll`: a stop → outcome ``aborted``, its
    reason the returned text or :data:`OPERATOR_STOP`). Exceptions (and Ctrl-C) stop the robot,
    are recorded in the sink as an ``aborted`` event, and propagate.

    With ``approach_only`` the session is the approach alone: it ends ``completed`` at the step
    that finds the TCP at the start pose, whose path command is neither sent nor logged, and
    the robot is stopped there (the rest check between repetitions,
    :class:`rehablfd.session.rest.DriftCheck`).
    """
    conv = BodyFrameConverter(setup.T_base_body)
    dt = float(backend.period)
    rows: list[list[float]] = []
    events: list[Event] = []
    compute: list[float] = []
    overruns = 0
    outcome, reason = Outcome.TIMEOUT, ""
    finished_at: float | None = None
    frozen = FrozenWrenchWatch(setup.frozen_ft_after_s, dt)
    reading = backend.read()
    state = (
        initial
        if initial is not None
        else initial_state(setup.path, reading.stamp, setup.params.a_max)
    )
    clock = StepClock(reading.stamp, dt)
    t_start = state.t
    gc.freeze()  # objects made so far are never collected: fewer, shorter GC pauses in the loop
    try:
        while True:
            c0 = wall_clock()
            stuck = frozen.fault(reading)
            if stuck and not reading.fault:
                reading = replace(reading, fault=stuck)
            measured = conv.measurement(reading)
            if reading.fault:
                measured = Measurement(
                    float("nan"), measured.position, measured.quaternion, measured.force
                )
            result = step(
                state, measured, setup.params, setup.path, setup.corridor, clock.dt(reading.stamp)
            )
            if (
                approach_only
                and not result.state.approaching
                and result.state.mode is not Mode.HALTED
            ):
                outcome = Outcome.COMPLETED
                break
            state = result.state
            sent = backend.send(
                conv.twist_to_base(result.command.linear, result.command.angular),
                result.command.acceleration,
            )
            elapsed = wall_clock() - c0
            compute.append(elapsed)
            if elapsed > dt:
                overruns += 1
            row = log_row(result, measured, conv.linear_to_body(sent))
            rows.append(row)
            if sink is not None:
                sink.append(row)
            for ev in result.events:
                events.append(ev)
                if sink is not None:
                    sink.event(ev.t, ev.kind.value, ev.detail)
            if reading.fault and sink is not None:
                sink.event(state.t, "backend_fault", reading.fault)
            if hook is not None:
                hook(reading, result)
            if state.mode is Mode.FINISHED and finished_at is None:
                finished_at = state.t
            ending = _ending(state, reading, setup, t_start, finished_at, should_stop)
            if ending is not None:
                outcome, reason = ending
                if outcome is Outcome.HALTED:
                    backend.stop()
                break
            backend.wait_period()
            reading = backend.read()
    except BaseException as exc:
        backend.stop()
        if sink is not None:
            try:
                sink.event(state.t, Outcome.ABORTED.value, f"{type(exc).__name__}: {exc}")
                sink.flush()
            except Exception:  # noqa: BLE001 - the log must not hide the original error
                pass
        raise
    finally:
        gc.unfreeze()
    backend.stop()
    if sink is not None:
        sink.flush()
    arr = np.asarray(rows, dtype=float).reshape(-1, len(LOG_COLUMNS))
    return SessionResult(
        outcome=outcome,
        halt_reason=reason,
        events=events,
        log={name: arr[:, i].copy() for i, name in enumerate(LOG_COLUMNS)},
        steps=len(rows),
        overruns=overruns,
        duration_s=float(state.t - t_start),
        compute_us=_percentiles_us(compute),
        final_state=state,
    )


def _ending(
    state: ControllerState,
    reading: RobotReading,
    setup: SessionSetup,
    t_start: float,
    finished_at: float | None,
    should_stop: StopPoll | None,
) -> tuple[Outcome, str] | None:
    """How the session ends after this step (outcome, reason), or None to go on: a halt, the goal
    held for the settle time, the time limit, a stop request — checked in that order."""
    if state.mode is Mode.HALTED:
        return Outcome.HALTED, (
            f"backend fault: {reading.fault}" if reading.fault else state.halt_reason
        )
    if (
        state.mode is Mode.FINISHED
        and finished_at is not None
        and state.t - finished_at >= setup.settle_after_finish_s
    ):
        return Outcome.COMPLETED, ""
    if state.t - t_start >= setup.max_duration_s:
        return Outcome.TIMEOUT, f"not finished after {setup.max_duration_s:g} s"
    if should_stop is not None:
        stop = should_stop()
        if stop:
            return Outcome.ABORTED, stop if isinstance(stop, str) else OPERATOR_STOP
    return None


def _percentiles_us(compute_s: list[float]) -> dict[str, float]:
    """p50, p99 and max [µs] of the loop's compute times [s] (NaN when none)."""
    us = np.asarray(compute_s) * 1e6
    if not us.size:
        return {"p50": float("nan"), "p99": float("nan"), "max": float("nan")}
    return {
        "p50": float(np.percentile(us, 50)),
        "p99": float(np.percentile(us, 99)),
        "max": float(us.max()),
    }
