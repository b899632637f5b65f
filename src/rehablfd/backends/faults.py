"""F/T sensor faults injected at the backend boundary, for the fault matrix (docs/reliability.md).

:class:`FaultyFtBackend` wraps any :class:`~rehablfd.backends.base.Backend` and corrupts the
wrench of its readings from ``t_start`` on (seconds after the first read), the way a failing
sensor or link would; commands, stop and everything else pass through untouched. The runtime and
the step see only what a real backend would hand them.

============  ===================================================  ===========================
kind          the reading from ``t_start`` for ``duration``        ``magnitude``
============  ===================================================  ===========================
``nan``       force NaN (a broken sample)                          –
``frozen``    the wrench held at its value at onset, the stamp     –
              running on (a stuck sensor, a live link)
``spike``     ``magnitude · direction`` added for ``duration``     [N]
              (default one period)
``dropout``   the whole reading held (stamp and all): no new data  –
``bias``      ``magnitude · (t − t_start) · direction`` added      [N/s]
              (drift of the sensor's offset)
``latency``   the wrench of ``magnitude`` seconds earlier, the     [s], whole periods
              stamp current (a delayed sensor path)
============  ===================================================  ===========================
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, replace
from typing import Any, Self

import numpy as np
from numpy.typing import NDArray

from rehablfd.backends.base import Backend, RobotReading
from rehablfd.errors import ParameterError

Array = NDArray[np.float64]

FAULT_KINDS = ("nan", "frozen", "spike", "dropout", "bias", "latency")


@dataclass(frozen=True)
class SensorFault:
    """One injected F/T fault (see the module's table).

    Attributes
    ----------
    kind : one of :data:`FAULT_KINDS`.
    t_start : onset, seconds after the backend's first reading [s].
    duration : how long it lasts [s] (``inf``: to the end; a spike's default is one period).
    magnitude : spike [N], bias drift rate [N/s] or latency [s].
    direction : (3,) direction of a spike or a bias, base frame (normalised).
    """

    kind: str
    t_start: float = 1.0
    duration: float = math.inf
    magnitude: float = 0.0
    direction: tuple[float, float, float] = (1.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        if self.kind not in FAULT_KINDS:
            raise ParameterError(
                f"sensor fault: unknown kind {self.kind!r}; expected one of {', '.join(FAULT_KINDS)}"
            )
        if not (math.isfinite(self.t_start) and self.t_start >= 0.0):
            raise ParameterError(
                f"sensor fault {self.kind}: t_start must be >= 0 s, got {self.t_start}"
            )
        if not self.duration > 0.0:
            raise ParameterError(
                f"sensor fault {self.kind}: duration must be > 0 s, got {self.duration}"
            )
        if not (math.isfinite(self.magnitude) and self.magnitude >= 0.0):
            raise ParameterError(
                f"sensor fault {self.kind}: magnitude must be finite and >= 0, got {self.magnitude}"
            )
        d = np.asarray(self.direction, dtype=float)
        if d.shape != (3,) or not np.all(np.isfinite(d)) or float(np.linalg.norm(d)) < 1e-9:
            raise ParameterError(
                f"sensor fault {self.kind}: direction must be a non-zero 3-vector, got {self.direction}"
            )


class FaultyFtBackend:
    """``inner`` with :class:`SensorFault` applied to its readings.

    Attributes
    ----------
    onset_stamp : stamp of the first corrupted reading (None before it).
    """

    def __init__(self, inner: Backend, fault: SensorFault) -> None:
        self.inner = inner
        self.fault = fault
        self.period = float(inner.period)
        self.onset_stamp: float | None = None
        self._t0: float | None = None
        self._held: RobotReading | None = None
        self._last: RobotReading | None = None
        d = np.asarray(fault.direction, dtype=float)
        self._dir = d / np.linalg.norm(d)
        n = round(fault.magnitude / self.period) if fault.kind == "latency" else 0
        self._delay: deque[Array] = deque(maxlen=n + 1)

    def __getattr__(self, name: str) -> Any:  # world, stop_calls, ... of the wrapped backend
        return getattr(self.inner, name)

    def read(self) -> RobotReading:
        r = self.inner.read()
        if self._t0 is None:
            self._t0 = float(r.stamp)
        f = self.fault
        t = float(r.stamp) - self._t0
        span = self.period if f.kind == "spike" and math.isinf(f.duration) else f.duration
        self._delay.append(np.asarray(r.wrench, dtype=float).copy())
        active = f.t_start - 1e-9 <= t < f.t_start + span - 1e-9
        if not active:
            self._last = r
            return r
        if self.onset_stamp is None:
            self.onset_stamp = float(r.stamp)
            self._held = self._last if self._last is not None else r
        out = self._corrupt(r, t)
        self._last = r
        return out

    def _corrupt(self, r: RobotReading, t: float) -> RobotReading:
        f, w = self.fault, np.asarray(r.wrench, dtype=float).copy()
        held = self._held if self._held is not None else r
        if f.kind == "dropout":
            return held
        if f.kind == "nan":
            w[:3] = math.nan
        elif f.kind == "frozen":
            w = np.asarray(held.wrench, dtype=float).copy()
        elif f.kind == "spike":
            w[:3] += f.magnitude * self._dir
        elif f.kind == "bias":
            w[:3] += f.magnitude * (t - f.t_start) * self._dir
        elif f.kind == "latency":
            w = self._delay[0].copy()
        return replace(r, wrench=w)

    def connect(self) -> None:
        self.inner.connect()

    def disconnect(self) -> None:
        self.inner.disconnect()

    def zero_ft_sensor(self) -> None:
        self.inner.zero_ft_sensor()

    def send(self, twist: Array, acceleration: float) -> Array:
        return self.inner.send(twist, acceleration)

    def wait_period(self) -> None:
        self.inner.wait_period()

    def stop(self) -> None:
        self.inner.stop()

    def __enter__(self) -> Self:
        self.inner.__enter__()
        return self

    def __exit__(self, *exc: object) -> None:
        self.inner.__exit__(*exc)
