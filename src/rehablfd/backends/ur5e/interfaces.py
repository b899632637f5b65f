"""The two ur_rtde interfaces, as far as the UR5e backend uses them, and their default factories.

The :class:`RtdeControl` / :class:`RtdeReceive` protocols list exactly the methods
:class:`~rehablfd.backends.ur5e.rtde.UrRtdeBackend` calls, with ur_rtde 1.6.5's signatures
(tests/backends/test_fake_rtde.py checks that each exists in the installed ur_rtde and that the
test stand-ins match). A factory takes the :class:`UrConfig` and returns a connected interface;
it may block (see :mod:`rehablfd.backends.ur5e.connect`).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, Protocol

from rehablfd.backends.ur5e.config import UrConfig
from rehablfd.errors import MissingDependencyError

#: ur_rtde's default ``ur_cap_port`` (only used with FLAG_USE_EXT_UR_CAP)
UR_CAP_PORT = 50002


class RtdeControl(Protocol):
    """The part of ``rtde_control.RTDEControlInterface`` (ur_rtde 1.6.5) this backend uses."""

    def speedL(self, xd: list[float], acceleration: float = 0.25, time: float = 0.0) -> bool: ...
    def speedStop(self, a: float = 10.0) -> bool: ...
    def initPeriod(self) -> Any: ...
    def waitPeriod(self, t_cycle_start: Any) -> None: ...
    def zeroFtSensor(self) -> bool: ...
    def setWatchdog(self, min_frequency: float = 10.0) -> bool: ...
    def kickWatchdog(self) -> bool: ...
    def setPayload(self, mass: float, cog: list[float]) -> bool: ...
    def setTcp(self, tcp_offset: list[float]) -> bool: ...
    def isConnected(self) -> bool: ...
    def isProgramRunning(self) -> bool: ...
    def stopScript(self) -> None: ...
    def disconnect(self) -> None: ...


class RtdeReceive(Protocol):
    """The part of ``rtde_receive.RTDEReceiveInterface`` (ur_rtde 1.6.5) this backend uses."""

    def getTimestamp(self) -> float: ...
    def getActualTCPPose(self) -> list[float]: ...
    def getActualTCPSpeed(self) -> list[float]: ...
    def getActualTCPForce(self) -> list[float]: ...
    def getSafetyMode(self) -> int: ...
    def getRobotMode(self) -> int: ...
    def getSpeedScaling(self) -> float: ...
    def isConnected(self) -> bool: ...
    def disconnect(self) -> None: ...


ControlFactory = Callable[[UrConfig], RtdeControl]
ReceiveFactory = Callable[[UrConfig], RtdeReceive]


def ur_rtde_control(config: UrConfig) -> RtdeControl:
    """Default factory: ``rtde_control.RTDEControlInterface(host, frequency, FLAGS_DEFAULT,
    50002, rt_priority)`` (blocks; call it through :func:`call_with_deadline`)."""
    try:
        import rtde_control
    except ImportError as exc:
        raise MissingDependencyError(
            "the UR5e backend needs ur_rtde: pip install 'rehab-lfd[robot]' (ur-rtde==1.6.5)"
        ) from exc
    cls = rtde_control.RTDEControlInterface
    return cls(config.host, config.frequency, cls.FLAGS_DEFAULT, UR_CAP_PORT, config.rt_priority)


def ur_rtde_receive(config: UrConfig) -> RtdeReceive:
    """Default factory: ``rtde_receive.RTDEReceiveInterface(host, frequency, [], False, False,
    rt_priority)`` (all outputs; blocks)."""
    try:
        import rtde_receive
    except ImportError as exc:
        raise MissingDependencyError(
            "the UR5e backend needs ur_rtde: pip install 'rehab-lfd[robot]' (ur-rtde==1.6.5)"
        ) from exc
    return rtde_receive.RTDEReceiveInterface(
        config.host, config.frequency, [], False, False, config.rt_priority
    )
