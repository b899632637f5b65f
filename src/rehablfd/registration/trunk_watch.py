"""Watching the patient's trunk during an exercise (issue 8, beyond the paper: its future work).

At a modest rate (:attr:`TrunkWatchConfig.period_s`, 1 Hz by default) the session asks for a
fresh body-frame measurement ``T_base_body_now`` and compares it with the registration's
``T_base_body_ref``::

    shift = |o_now − o_ref|                       origin displacement [m]
    turn  = angle(R_ref^T R_now)                  rotation of the trunk [deg]

Beyond :attr:`~TrunkWatchConfig.max_shift_m` or :attr:`~TrunkWatchConfig.max_turn_deg` the
watch latches a :class:`TrunkShift`, writes a ``trunk_shift`` event to the session log and asks
the runtime to stop (its ``should_stop`` poll: the robot stops, the outcome is ``aborted``) — the
exercise is paused; re-register (``rehab register``) and start again. A sample without a
usable measurement (trunk out of view, MediaPipe miss) is counted and written as a
``trunk_watch_skipped`` event; it never stops the exercise by itself.

:class:`TrunkWatch` plugs into :func:`rehablfd.runtime.run_session` through its public
arguments, ``hook=watch.hook`` and ``should_stop=watch.should_stop``; the measurement is a
callable ``measure(t) -> T_base_body or None``. Its comparison (:func:`trunk_change`) is pure.
In simulation the measurement is synchronous (simulated time waits for the render); on the
robot it runs beside the 500 Hz loop in a camera thread
(:class:`rehablfd.registration.watch_thread.WatchThread`, whose hook calls :meth:`report` from
the control thread).
"""

from __future__ import annotations

import math
import threading
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rehablfd.errors import ParameterError

Array = NDArray[np.float64]


@dataclass(frozen=True)
class TrunkWatchConfig:
    """Limits [m], [deg] and the sampling period [s] of the trunk watch."""

    max_shift_m: float = 0.05
    max_turn_deg: float = 10.0
    period_s: float = 1.0

    def __post_init__(self) -> None:
        for name in ("max_shift_m", "max_turn_deg", "period_s"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ParameterError(f"TrunkWatchConfig.{name}: expected > 0, got {v}")


@dataclass(frozen=True)
class TrunkShift:
    """A trunk movement beyond the limits at time ``t`` [s] (session clock)."""

    t: float
    shift_m: float
    turn_deg: float
    config: TrunkWatchConfig

    @property
    def detail(self) -> str:
        return (
            f"trunk moved {self.shift_m * 100:.1f} cm and turned {self.turn_deg:.1f} deg since the registration "
            f"(limits {self.config.max_shift_m * 100:.0f} cm, {self.config.max_turn_deg:.0f} deg): "
            "exercise paused, re-register the patient"
        )


def trunk_change(T_ref: Array, T_now: Array) -> tuple[float, float]:
    """(origin displacement [m], rotation angle [deg]) of ``T_now`` relative to ``T_ref``."""
    a, b = np.asarray(T_ref, float), np.asarray(T_now, float)
    shift = float(np.linalg.norm(b[:3, 3] - a[:3, 3]))
    c = (float(np.trace(a[:3, :3].T @ b[:3, :3])) - 1.0) / 2.0
    return shift, float(np.degrees(np.arccos(np.clip(c, -1.0, 1.0))))


class TrunkWatch:
    """The session side of the watch (module docstring). Thread-safe :meth:`report`."""

    def __init__(
        self,
        T_base_body_ref: Array,
        measure: Callable[[float], Array | None] | None = None,
        config: TrunkWatchConfig | None = None,
        sink: Any = None,
    ) -> None:
        self.T_ref = np.asarray(T_base_body_ref, float).copy()
        self.config = config or TrunkWatchConfig()
        self._measure = measure
        #: the session log (``event``); may be set after construction (the robot's log opens late)
        self.sink = sink
        self._lock = threading.Lock()
        self._next_t: float | None = None
        self.shift: TrunkShift | None = None
        self.samples: list[tuple[float, float, float]] = []
        self.skipped = 0

    def report(self, t: float, T_base_body_now: Array | None) -> TrunkShift | None:
        """Record one measurement at session time ``t`` [s] (None: no usable view)."""
        with self._lock:
            if T_base_body_now is None:
                self.skipped += 1
                if self.sink is not None:
                    self.sink.event(t, "trunk_watch_skipped", "no usable view of the trunk")
                return None
            shift, turn = trunk_change(self.T_ref, T_base_body_now)
            self.samples.append((t, shift, turn))
            if self.shift is None and (
                shift > self.config.max_shift_m or turn > self.config.max_turn_deg
            ):
                self.shift = TrunkShift(t, shift, turn, self.config)
                if self.sink is not None:
                    self.sink.event(t, "trunk_shift", self.shift.detail)
            return self.shift

    def hook(self, reading: Any, result: Any) -> None:
        """A :class:`rehablfd.runtime.StepHook`: measures every ``period_s`` of session time."""
        if self._measure is None or self.shift is not None:
            return
        t = float(result.state.t)
        if self._next_t is None:
            self._next_t = t + self.config.period_s
            return
        if t >= self._next_t:
            self._next_t = t + self.config.period_s
            self.report(t, self._measure(t))

    def should_stop(self) -> str:
        """The shift's description once one is latched, else "" (a
        :data:`rehablfd.runtime.StopPoll`: the runtime stops the robot with it as the reason)."""
        return self.shift.detail if self.shift is not None else ""
