"""An ideal kinematic robot: the TCP integrates the commanded twist exactly, no dynamics.

Not a simulation of a UR5e (that is :mod:`rehablfd.backends.mujoco_ur5e`): a test double for the
runtime and a planning preview (``--dry-run`` style), with a scripted force input. Implements the
:class:`~rehablfd.backends.base.Backend` protocol.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

from rehablfd.backends.base import RobotReading
from rehablfd.geometry import quaternion as quat

Array = NDArray[np.float64]

#: force(t, position_base, quaternion_base) -> wrench (6,) the "patient" applies, base frame
ForceScript = Callable[[float, Array, Array], Array]


class IdealKinematicBackend:
    """Perfect velocity tracking at ``period``; ``wrench`` comes from ``force_script``."""

    def __init__(
        self,
        position: Array,
        quaternion: Array,
        period: float = 0.002,
        force_script: ForceScript | None = None,
    ) -> None:
        self.period = float(period)
        self._p = np.array(position, dtype=float)
        self._q = quat.normalize(np.array(quaternion, dtype=float))
        self._twist = np.zeros(6)
        self._t = 0.0
        self._force_script = force_script
        self.connected = False
        self.stop_calls = 0
        self.sent: list[Array] = []

    def connect(self) -> None:
        self.connected = True

    def disconnect(self) -> None:
        self.stop()
        self.connected = False

    def zero_ft_sensor(self) -> None:
        pass

    def read(self) -> RobotReading:
        wrench = (
            np.zeros(6)
            if self._force_script is None
            else np.asarray(
                self._force_script(self._t, self._p.copy(), self._q.copy()), dtype=float
            )
        )
        return RobotReading(self._t, self._p.copy(), self._q.copy(), self._twist.copy(), wrench)

    def send(self, twist: Array, acceleration: float) -> Array:
        self._twist = np.array(twist, dtype=float)
        self.sent.append(self._twist.copy())
        return self._twist.copy()

    def wait_period(self) -> None:
        self._p = self._p + self._twist[:3] * self.period
        self._q = quat.normalize(
            quat.multiply(quat.from_rotvec(self._twist[3:] * self.period), self._q)
        )
        self._t += self.period

    def stop(self) -> None:
        self.stop_calls += 1
        self._twist = np.zeros(6)

    def __enter__(self) -> IdealKinematicBackend:
        self.connect()
        return self

    def __exit__(self, *exc: object) -> None:
        self.disconnect()
