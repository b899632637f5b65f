"""The 500 Hz loop: the only place that knows about clocks, backends and logs.

One loop for every backend (MuJoCo or a real UR5e)::

    reading  = backend.read()                    # base frame
    measured = to_body(reading)                  # through T_body_base (the registration)
    result   = control.step(state, measured, ...)  # pure
    backend.send(to_base(result.command))        # base frame, speedL-like
    sink.append(log row); sink.event(...)        # incremental (≤ 1 s lost on a crash)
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
from rehablfd.geometry import quaternion as quat
from rehablfd.learning.reference import ReferencePath
from rehablfd.store.db import LOG_COLUMNS

Array = NDArray[np.float64]

_MODE_CODE = {Mode.FORWARD: 0.0, Mode.REVERSING: 1.0, Mode.HALTED: 2.0, Mode.FINISHED: 3.0}


class LogSink(Protocol):
    """Where the runtime writes the session as it goes (e.g. :class:`rehablfd.store.db.SessionWriter`)."""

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

    Attributes:
        path: the reference, body frame, scaled to this patient.
        corridor: the GMR corridor (``limits(s)``), or None (no corridor supervision).
        params: controller parameters (mode, gains, limits).
        T_base_body: the patient's body frame in the robot base frame (registration), (4, 4).
        max_duration_s: the session stops (outcome ``timeout``) after this long [s].
        settle_after_finish_s: time spent at the goal after FINISHED before stopping [s].
        frozen_ft_after_s: a wrench that has not changed in a single digit for this long is a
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
            raise ParameterError(f"max_duration_s: expected a positive duration, got {self.max_duration_s}")
        frozen = self.frozen_ft_after_s
        if frozen is not None and not (math.isfinite(frozen) and 0.0 < frozen <= 1.0):
            raise ParameterError(f"frozen_ft_after_s: expected a duration in (0, 1] s or None, got {frozen}")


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
    """What happened. ``log`` holds the :data:`~rehablfd.store.db.LOG_COLUMNS` as arrays."""

    outcome: str  # completed | halted | timeout | aborted
    halt_reason: str
    events: list[Event]
    log: dict[str, Array]
    steps: int
    overruns: int
    duration_s: float
    compute_us: dict[str, float] = field(default_factory=dict)
    final_state: ControllerState | None = None


class BodyFrameConverter:
    """Readings base → body and commands body → base through ``T_base_body`` (conventions.md).

    Runs twice per control period, so it works on plain floats and single matrix products
    (numpy's per-call overhead dominates for 3- and 4-vectors; ``ndarray.dot`` costs about a
    third of ``@`` on them with numpy 1.26)."""

    def __init__(self, T_base_body: Array) -> None:
        self.T_base_body = frames.check_transform(T_base_body, "T_base_body")
        self.T_body_base = frames.invert(self.T_base_body)
        self._R_body_base = self.T_body_base[:3, :3]
        self._R_base_body = self.T_base_body[:3, :3]
        self._RT_body_base = np.ascontiguousarray(self._R_body_base.T)  # rows @ R^T = (R @ v) per row
        self._p_body_base = self.T_body_base[:3, 3].copy()
        self._q_body_base = quat.from_matrix(self._R_body_base)
        self._q_body_base_floats = tuple(self._q_body_base.tolist())
        # command rows (linear, angular) @ R_base_body^T
        self._RT_base_body = np.ascontiguousarray(self._R_base_body.T)

    def measurement(self, reading: RobotReading) -> Measurement:
        p = self._R_body_base.dot(np.asarray(reading.tcp_position, float)) + self._p_body_base
        # Hamilton product q_body_base * q_base_tcp (quaternion.multiply for one pair)
        w1, x1, y1, z1 = self._q_body_base_floats
        w2, x2, y2, z2 = np.asarray(reading.tcp_quaternion, float).tolist()
        q = np.array((w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
                      w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
                      w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
                      w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2))
        wrench = np.asarray(reading.wrench, float)
        if wrench.shape[0] >= 6:
            ft = wrench[:6].reshape(2, 3).dot(self._RT_body_base)  # rows: force, torque (body axes)
            f, tq = ft[0], ft[1]
        else:
            f, tq = self._R_body_base.dot(wrench[:3]), None
        return Measurement(stamp=float(reading.stamp), position=p, quaternion=q, force=f, torque=tq)

    def twist_to_base(self, linear: Array, angular: Array) -> Array:
        out = np.empty(6)
        out[:3] = linear
        out[3:] = angular
        return out.reshape(2, 3).dot(self._RT_base_body).reshape(6)

    def point_to_base(self, p_body: Array) -> Array:
        return frames.apply(self.T_base_body, p_body)


def log_row(result: StepResult, measured: Measurement) -> list[float]:
    """One row of :data:`LOG_COLUMNS` from a step's output."""
    st, d, cmd = result.state, result.diagnostics, result.command
    p = np.asarray(measured.position, dtype=float).reshape(-1)
    f = np.asarray(measured.force, dtype=float).reshape(-1)
    px, py, pz = p.tolist() if p.shape == (3,) else (math.nan,) * 3
    fx, fy, fz = f.tolist() if f.shape == (3,) else (math.nan,) * 3
    fo = d.f_o
    rp = d.ref_position
    vx, vy, vz = np.asarray(cmd.linear, dtype=float).tolist()
    return [
        st.t, st.s, st.s_dot, d.progress, _MODE_CODE[st.mode],
        px, py, pz,
        float(rp[0]), float(rp[1]), float(rp[2]),
        fx, fy, fz,
        d.force_norm, d.f_t, math.sqrt(fo[0] ** 2 + fo[1] ** 2 + fo[2] ** 2),
        d.corridor_lower, d.corridor_upper,
        vx, vy, vz,
        d.position_error,
    ]


#: one step integrates at most this many periods (one late package does not make the phase jump;
#: the staleness check halts on longer gaps), and at least this many (the controller needs dt > 0)
MAX_STEP_PERIODS = 5.0
MIN_STEP_PERIODS = 0.25


class StepClock:
    """The time [s] each control step integrates: the robot clock's advance (stamp differences).

    A real robot moves for the wall-clock time between two ``speedL`` commands, not for the
    nominal period: a loop that runs slower than 500 Hz and integrates the phase with the nominal
    2 ms lets the arm run ahead of its reference by the ratio (measured with ur_rtde 1.6.5 and the
    controller emulator on a loaded 2-core machine: 3.1 ms a step, the arm 1.6x ahead, a tunnel
    exit after 4 s; docs/robot.md). Rules, per reading:

    * a stamp within 1 % of one period after the previous one (a simulation, a punctual robot):
      exactly ``period``, so fixed-step backends are bit-identical;
    * a repeated stamp (no new data): ``period``, owed back from the next advance, so that the
      controller's clock still runs ahead of a frozen stamp and the staleness check trips as before;
    * otherwise the advance less what is owed, clipped to ``[MIN_STEP_PERIODS, MAX_STEP_PERIODS]``
      periods (time credited below the advance is owed too);
    * a stamp that is not a number: ``period``.
    """

    def __init__(self, first_stamp: float, period: float) -> None:
        self.period = float(period)
        self.previous = float(first_stamp) - self.period
        self.owed = 0.0

    def dt(self, stamp: float) -> float:
        period = self.period
        delta = float(stamp) - self.previous
        if delta - delta != 0.0:  # NaN or inf
            return period
        self.previous = float(stamp)
        if delta <= 0.0:
            self.owed += period
            return period
        if self.owed == 0.0 and abs(delta - period) <= 0.01 * period:
            return period
        target = delta - self.owed
        dt = min(max(target, MIN_STEP_PERIODS * period), MAX_STEP_PERIODS * period)
        self.owed = max(0.0, dt - target)
        return dt


def run_session(
    backend: Backend,
    setup: SessionSetup,
    *,
    sink: LogSink | None = None,
    hook: StepHook | None = None,
    should_stop: StopPoll | None = None,
    wall_clock: Callable[[], float] = time.perf_counter,
    initial: ControllerState | None = None,
) -> SessionResult:
    """Run one exercise on a connected backend until it finishes, halts or times out.

    The backend must already be connected, its F/T sensor zeroed, and its TCP at the start of the
    path (the caller's job: simulation reset or the robot's approach move). ``should_stop`` is
    polled every step (:data:`StopPoll`: a stop → outcome ``aborted``, its reason the returned
    text or :data:`OPERATOR_STOP`). Exceptions (and Ctrl-C) stop the
    robot, are recorded in the sink as an ``aborted`` event, and propagate.
    """
    conv = BodyFrameConverter(setup.T_base_body)
    dt = float(backend.period)
    rows: list[list[float]] = []
    events: list[Event] = []
    compute: list[float] = []
    overruns = 0
    outcome, reason = "timeout", ""
    finished_at: float | None = None
    frozen = FrozenWrenchWatch(setup.frozen_ft_after_s, dt)
    reading = backend.read()
    state = initial if initial is not None else initial_state(setup.path, reading.stamp, setup.params.a_max)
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
                measured = Measurement(float("nan"), measured.position, measured.quaternion, measured.force)
            result = step(state, measured, setup.params, setup.path, setup.corridor, clock.dt(reading.stamp))
            state = result.state
            sent = backend.send(conv.twist_to_base(result.command.linear, result.command.angular),
                                result.command.acceleration)
            del sent
            elapsed = wall_clock() - c0
            compute.append(elapsed)
            if elapsed > dt:
                overruns += 1
            row = log_row(result, measured)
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
            if state.mode is Mode.HALTED:
                backend.stop()
                outcome, reason = "halted", (f"backend fault: {reading.fault}" if reading.fault else state.halt_reason)
                break
            if state.mode is Mode.FINISHED:
                finished_at = state.t if finished_at is None else finished_at
                if state.t - finished_at >= setup.settle_after_finish_s:
                    outcome = "completed"
                    break
            if state.t - t_start >= setup.max_duration_s:
                outcome, reason = "timeout", f"not finished after {setup.max_duration_s:g} s"
                break
            if should_stop is not None:
                stop = should_stop()
                if stop:
                    outcome, reason = "aborted", stop if isinstance(stop, str) else OPERATOR_STOP
                    break
            backend.wait_period()
            reading = backend.read()
    except BaseException as exc:
        backend.stop()
        if sink is not None:
            try:
                sink.event(state.t, "aborted", f"{type(exc).__name__}: {exc}")
                sink.flush()
            except Exception:  # noqa: BLE001, S110 - the log must not hide the original error
                pass
        raise
    finally:
        gc.unfreeze()
    backend.stop()
    if sink is not None:
        sink.flush()
    arr = np.asarray(rows, dtype=float).reshape(-1, len(LOG_COLUMNS))
    log = {name: arr[:, i].copy() for i, name in enumerate(LOG_COLUMNS)}
    us = np.asarray(compute) * 1e6
    return SessionResult(
        outcome=outcome,
        halt_reason=reason,
        events=events,
        log=log,
        steps=len(rows),
        overruns=overruns,
        duration_s=float(state.t - t_start),
        compute_us={
            "p50": float(np.percentile(us, 50)) if us.size else float("nan"),
            "p99": float(np.percentile(us, 99)) if us.size else float("nan"),
            "max": float(us.max()) if us.size else float("nan"),
        },
        final_state=state,
    )
