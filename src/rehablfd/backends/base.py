"""The one small interface between the runtime and a robot (simulated or real).

A backend knows only the robot's **base** frame. The runtime converts readings to the body
frame and commands back through the registration ``T_base_body`` (docs/conventions.md).

The runtime's loop is the same for every backend::

    with backend:                      # connect ... disconnect (stop on every exit path)
        backend.zero_ft_sensor()       # handle unloaded
        while running:
            reading = backend.read()
            twist = control.step(...)  # pure
            sent = backend.send(twist) # returns what was actually sent after the backend's clipping
            backend.wait_period()      # sim: advance physics one period; robot: RTDE waitPeriod

``stop()`` must be safe to call at any time, any number of times, and must not raise.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol, Self, runtime_checkable

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]


@dataclass(frozen=True)
class RobotReading:
    """One sample from the robot, base frame, SI units.

    Attributes:
        stamp: time of the sample on the backend's clock [s] (sim time or robot time).
        tcp_position: (3,) TCP position [m].
        tcp_quaternion: (4,) TCP orientation, w-x-y-z.
        tcp_twist: (6,) measured TCP twist (v [m/s], w [rad/s]).
        wrench: (6,) force [N] and torque [N m] **the patient applies on the robot** at the TCP,
            base-frame axes, zeroed at the last :meth:`Backend.zero_ft_sensor`.
        fault: empty when all is well, else a one-line description (protective stop, lost
            connection, ...) — the runtime halts on any fault.
    """

    stamp: float
    tcp_position: Array
    tcp_quaternion: Array
    tcp_twist: Array
    wrench: Array
    fault: str = ""
    extra: dict[str, float] = field(default_factory=dict)


class StopOnExit:
    """Context-manager half of a backend, written once: ``with backend:`` connects, and leaving the
    block — normally, on an exception, on Ctrl-C — calls ``stop()`` then ``disconnect()``, even if
    ``stop()`` itself fails."""

    def connect(self) -> None:  # pragma: no cover - provided by the backend
        raise NotImplementedError

    def stop(self) -> None:  # pragma: no cover - provided by the backend
        raise NotImplementedError

    def disconnect(self) -> None:  # pragma: no cover - provided by the backend
        raise NotImplementedError

    def __enter__(self) -> Self:
        self.connect()
        return self

    def __exit__(self, *exc: object) -> None:
        try:
            self.stop()
        finally:
            self.disconnect()


@runtime_checkable
class Backend(Protocol):
    """What the runtime needs from a robot."""

    #: control period [s] (0.002 for 500 Hz)
    period: float

    def connect(self) -> None: ...

    def disconnect(self) -> None: ...

    def zero_ft_sensor(self) -> None: ...

    def read(self) -> RobotReading: ...

    def send(self, twist: Array, acceleration: float) -> Array:
        """Command a TCP twist (6,) [m/s, rad/s] in the base frame with the given acceleration
        limit [m/s²]; returns the twist actually commanded after the backend's own clipping."""
        ...

    def wait_period(self) -> None: ...

    def stop(self) -> None:
        """Decelerate to standstill (speedStop). Never raises."""
        ...

    def __enter__(self) -> Backend: ...

    def __exit__(self, *exc: object) -> None: ...
