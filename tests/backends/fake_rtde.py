"""A STAND-IN for ur_rtde's two interfaces at the Python boundary — not a robot simulator.

``FakeRtdeControl`` and ``FakeRtdeReceive`` have the constructor and method signatures of
ur_rtde 1.6.5's ``RTDEControlInterface`` / ``RTDEReceiveInterface`` (test_fake_rtde.py checks
them against the installed library) and share one :class:`FakeUrController`: a kinematic point
that follows ``speedL`` with the requested acceleration, a wrist F/T reading made of an external
force (what the patient applies on the tool), a drift offset and the zero set by
``zeroFtSensor``, the controller's safety/robot modes, and a record of every call.

What it cannot tell: whether the real controller's data, timing, frames or signs are what
ur_rtde's documentation says. That needs a UR5e (or URSim); see docs/robot.md.
"""

from __future__ import annotations

import datetime
import threading
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from rehablfd.geometry import quaternion as quat


@dataclass
class FakeUrController:
    """The shared, mutable state behind one pair of fake interfaces."""

    frequency: float = 500.0
    position: np.ndarray = field(default_factory=lambda: np.array([0.4, -0.1, 0.3]))
    rotvec: np.ndarray = field(default_factory=lambda: np.array([0.0, np.pi, 0.0]))  # tool down
    twist: np.ndarray = field(default_factory=lambda: np.zeros(6))
    target: np.ndarray = field(default_factory=lambda: np.zeros(6))
    acceleration: float = 1.0
    external_wrench: np.ndarray = field(default_factory=lambda: np.zeros(6))
    drift_wrench: np.ndarray = field(default_factory=lambda: np.zeros(6))
    zero_wrench: np.ndarray = field(default_factory=lambda: np.zeros(6))
    timestamp: float = 1234.5
    safety_mode: int = 1
    robot_mode: int = 7
    program_running: bool = True
    #: whether constructing the control interface starts its script (as ur_rtde's upload does)
    script_starts: bool = True
    connected: bool = True
    speed_scaling: float = 1.0
    #: the data stop updating (a dead link that isConnected does not report)
    frozen: bool = False
    payload: tuple[float, list[float]] | None = None
    tcp: list[float] | None = None
    watchdog_hz: float = 0.0
    last_feed: float = 0.0
    calls: list[tuple[str, tuple[Any, ...]]] = field(default_factory=list)
    #: called at the start of every waitPeriod with the controller (may raise, e.g. Ctrl-C)
    on_wait: Callable[[FakeUrController], None] | None = None
    #: method name → exception raised on its next call
    fail_next: dict[str, BaseException] = field(default_factory=dict)
    #: released to let a stalling constructor return
    stall_release: threading.Event = field(default_factory=threading.Event)

    @property
    def dt(self) -> float:
        return 1.0 / self.frequency

    def record(self, name: str, *args: Any) -> None:
        self.calls.append((name, args))
        exc = self.fail_next.pop(name, None)
        if exc is not None:
            raise exc

    def names(self) -> list[str]:
        return [name for name, _ in self.calls]

    def step(self) -> None:
        """Advance one period: the twist approaches the target at ``acceleration``; the pose
        integrates the twist; the watchdog stops the script when not fed in time."""
        if self.frozen:
            return
        dt = self.dt
        for part in (slice(0, 3), slice(3, 6)):
            delta = self.target[part] - self.twist[part]
            norm = float(np.linalg.norm(delta))
            limit = self.acceleration * dt
            self.twist[part] += delta if norm <= limit else delta * (limit / norm)
        self.position = self.position + self.twist[:3] * dt
        q = quat.multiply(quat.from_rotvec(self.twist[3:] * dt), quat.from_rotvec(self.rotvec))
        self.rotvec = quat.to_rotvec(q)
        self.timestamp += dt
        if self.watchdog_hz > 0 and self.timestamp - self.last_feed > 1.0 / self.watchdog_hz:
            self.program_running = False
            self.target = np.zeros(6)

    def stall(self, seconds: float) -> None:
        """The Python process hangs for ``seconds`` of controller time (no input arrives)."""
        for _ in range(round(seconds * self.frequency)):
            self.step()

    def clock(self) -> float:
        """The controller's clock [s], for the backend's ``clock=`` (time passes in waitPeriod)."""
        return self.timestamp

    def sleep(self, seconds: float) -> None:
        """For the backend's ``sleep=``: the controller runs on while Python sleeps."""
        for _ in range(max(1, round(seconds * self.frequency))):
            self.step()

    def feed(self) -> None:
        self.last_feed = self.timestamp

    # factories with the (UrConfig) -> interface shape the backend takes
    def control_factory(self, config: Any) -> FakeRtdeControl:
        return FakeRtdeControl(
            config.host, config.frequency, 1, 50002, config.rt_priority, controller=self
        )

    def receive_factory(self, config: Any) -> FakeRtdeReceive:
        return FakeRtdeReceive(
            config.host, config.frequency, [], False, False, config.rt_priority, controller=self
        )


class FakeRtdeControl:
    """Stand-in for ``rtde_control.RTDEControlInterface`` (ur_rtde 1.6.5 signatures)."""

    def __init__(
        self,
        hostname: str,
        frequency: float = -1.0,
        flags: int = 1,
        ur_cap_port: int = 50002,
        rt_priority: int = 0,
        *,
        controller: FakeUrController,
    ) -> None:
        self.hostname = hostname
        self._c = controller
        controller.record("control.__init__", hostname, frequency, flags, ur_cap_port, rt_priority)
        controller.program_running = controller.script_starts
        controller.watchdog_hz = 0.0

    def speedL(self, xd: list[float], acceleration: float = 0.25, time: float = 0.0) -> bool:
        c = self._c
        c.record("speedL", list(xd), acceleration, time)
        if not (c.program_running and c.connected) or c.safety_mode not in (1, 2):
            return False
        c.target = np.asarray(xd, dtype=float).copy()
        c.acceleration = float(acceleration)
        c.feed()
        return True

    def speedStop(self, a: float = 10.0) -> bool:
        c = self._c
        c.record("speedStop", a)
        c.target = np.zeros(6)
        c.acceleration = float(a)
        c.feed()
        return c.program_running

    def servoStop(self, a: float = 10.0) -> bool:
        self._c.record("servoStop", a)
        return True

    def initPeriod(self) -> datetime.timedelta:
        self._c.record("initPeriod")
        return datetime.timedelta(seconds=self._c.timestamp)

    def waitPeriod(self, arg0: datetime.timedelta) -> None:
        c = self._c
        c.record("waitPeriod", arg0)
        if c.on_wait is not None:
            c.on_wait(c)
        c.step()

    def zeroFtSensor(self) -> bool:
        c = self._c
        c.record("zeroFtSensor")
        c.zero_wrench = c.external_wrench + c.drift_wrench
        return True

    def setWatchdog(self, min_frequency: float = 10.0) -> bool:
        c = self._c
        c.record("setWatchdog", min_frequency)
        c.watchdog_hz = float(min_frequency)
        c.feed()
        return True

    def kickWatchdog(self) -> bool:
        self._c.record("kickWatchdog")
        self._c.feed()
        return True

    def setPayload(self, arg0: float, arg1: list[float]) -> bool:
        self._c.record("setPayload", arg0, list(arg1))
        self._c.payload = (float(arg0), list(arg1))
        return True

    def setTcp(self, arg0: list[float]) -> bool:
        self._c.record("setTcp", list(arg0))
        self._c.tcp = list(arg0)
        return True

    def isConnected(self) -> bool:
        return self._c.connected

    def isProgramRunning(self) -> bool:
        return self._c.program_running

    def stopScript(self) -> None:
        self._c.record("stopScript")
        self._c.program_running = False

    def disconnect(self) -> None:
        self._c.record("control.disconnect")


class FakeRtdeReceive:
    """Stand-in for ``rtde_receive.RTDEReceiveInterface`` (ur_rtde 1.6.5 signatures)."""

    def __init__(
        self,
        hostname: str,
        frequency: float = -1.0,
        variables: list[str] | None = None,
        verbose: bool = False,
        use_upper_range_registers: bool = False,
        rt_priority: int = 0,
        *,
        controller: FakeUrController,
    ) -> None:
        self.hostname = hostname
        self._c = controller
        controller.record("receive.__init__", hostname, frequency)

    def getTimestamp(self) -> float:
        return self._c.timestamp

    def getActualTCPPose(self) -> list[float]:
        self._c.record("getActualTCPPose")
        return [*map(float, self._c.position), *map(float, self._c.rotvec)]

    def getActualTCPSpeed(self) -> list[float]:
        return [float(v) for v in self._c.twist]

    def getActualTCPForce(self) -> list[float]:
        c = self._c
        return [float(v) for v in c.external_wrench + c.drift_wrench - c.zero_wrench]

    def getSafetyMode(self) -> int:
        return self._c.safety_mode

    def getRobotMode(self) -> int:
        return self._c.robot_mode

    def getSpeedScaling(self) -> float:
        return self._c.speed_scaling

    def isProtectiveStopped(self) -> bool:
        return self._c.safety_mode == 3

    def isConnected(self) -> bool:
        return self._c.connected

    def disconnect(self) -> None:
        self._c.record("receive.disconnect")
