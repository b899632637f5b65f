"""Configuration of the real UR5e backend, and the UR controller's status codes.

Every number here is either a property of the hardware set-up (the handle's mass) or a limit the
software enforces *in addition to* the robot's own safety configuration (docs/robot.md). The
robot-side limits are the safety-rated ones; these are a second, non-rated layer.

Status codes are UR's RTDE output values (``safety_mode``, ``robot_mode``), as returned by
``RTDEReceiveInterface.getSafetyMode()`` / ``getRobotMode()`` in ur_rtde 1.6.5.
"""

from __future__ import annotations

import ipaddress
import math
import re
from dataclasses import dataclass, replace

import numpy as np

from rehablfd.errors import ParameterError

#: UR ``safety_mode`` values (RTDE guide); only NORMAL and REDUCED allow motion here.
SAFETY_MODE_NAMES: dict[int, str] = {
    1: "NORMAL",
    2: "REDUCED",
    3: "PROTECTIVE_STOP",
    4: "RECOVERY",
    5: "SAFEGUARD_STOP",
    6: "SYSTEM_EMERGENCY_STOP",
    7: "ROBOT_EMERGENCY_STOP",
    8: "VIOLATION",
    9: "FAULT",
    10: "VALIDATE_JOINT_ID",
    11: "UNDEFINED_SAFETY_MODE",
    12: "AUTOMATIC_MODE_SAFEGUARD_STOP",
    13: "SYSTEM_THREE_POSITION_ENABLING_STOP",
}
SAFETY_MODES_OK: frozenset[int] = frozenset({1, 2})

#: UR ``robot_mode`` values (ur_rtde's getRobotMode docstring); motion needs RUNNING.
ROBOT_MODE_NAMES: dict[int, str] = {
    -1: "NO_CONTROLLER",
    0: "DISCONNECTED",
    1: "CONFIRM_SAFETY",
    2: "BOOTING",
    3: "POWER_OFF",
    4: "POWER_ON",
    5: "IDLE",
    6: "BACKDRIVE",
    7: "RUNNING",
    8: "UPDATING_FIRMWARE",
}
ROBOT_MODE_RUNNING = 7

#: TCP ports of the UR controller that ur_rtde's constructors open (fixed by UR).
RTDE_PORT = 30004
DASHBOARD_PORT = 29999
SCRIPT_PORT = 30003

#: Hard ceilings no configuration may exceed (a rehabilitation robot moves slowly).
MAX_LINEAR_SPEED_CEILING = 0.5  # [m/s]
MAX_ANGULAR_SPEED_CEILING = 1.5  # [rad/s]
MAX_ACCELERATION_CEILING = 2.0  # [m/s²]
MAX_DECELERATION_CEILING = 20.0  # [m/s²]


def safety_mode_name(mode: int) -> str:
    """Readable name of a UR safety mode code (``"UNKNOWN(42)"`` for an unknown code)."""
    return SAFETY_MODE_NAMES.get(int(mode), f"UNKNOWN({int(mode)})")


def robot_mode_name(mode: int) -> str:
    """Readable name of a UR robot mode code."""
    return ROBOT_MODE_NAMES.get(int(mode), f"UNKNOWN({int(mode)})")


def _positive(name: str, value: float) -> None:
    if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
        raise ParameterError(f"UrConfig.{name}: expected a finite number > 0, got {value!r}")


_HOST_LABEL = re.compile(r"[A-Za-z0-9](?:[A-Za-z0-9-]{0,61}[A-Za-z0-9])?")


def check_host(text: str, what: str = "host") -> str:
    """``text`` as the robot's address: an IPv4 or IPv6 literal, or a host name of RFC 1123
    labels (letters, digits, inner hyphens; 1-63 characters each, 253 in all). Anything else
    (``not..a..host``, a URL, a space) is a :class:`ParameterError` here, before a socket sees it
    (the IDNA codec would raise a ``UnicodeError`` on an empty label)."""
    host = str(text).strip()
    try:
        return str(ipaddress.ip_address(host))
    except ValueError:
        pass
    name = host.removesuffix(".")
    labels = name.split(".")
    if (
        not name
        or len(name) > 253
        or not all(_HOST_LABEL.fullmatch(label) for label in labels)
        or labels[-1].isdigit()
    ):
        raise ParameterError(f"{what}: expected an IPv4/IPv6 address or a host name, got {text!r}")
    return host


@dataclass(frozen=True)
class UrConfig:
    """How to reach and drive one UR5e (e-Series) through ur_rtde.

    Attributes
    ----------
    host
        IP address or host name of the UR controller.
    frequency
        RTDE control frequency [Hz]; 500 on e-Series (the loop period is 1/frequency).
    connect_timeout_s
        deadline [s] for the socket probes of the controller's ports
        (ur_connect.probe_controller): an unreachable or silent host fails within it.
    construct_timeout_s
        deadline [s] for each of ur_rtde's two constructors (the control
        interface uploads and starts its script, about a second on a real robot).
    connect_backstop_s
        extra time [s] after which a constructor that is still blocked
        (ur_rtde 1.6.5 holds the GIL while it blocks) ends the process with exit status 1
        through :func:`faulthandler.dump_traceback_later`; 0 disables the backstop.
    handle_mass_kg
        mass of the wrist handle and everything mounted after the flange [kg],
        sent with ``setPayload`` so the controller compensates its weight in the TCP force.
    handle_cog_m
        (3,) centre of mass of the handle in the **flange** frame [m].
    tcp_in_flange
        optional (6,) UR pose ``[x, y, z, rx, ry, rz]`` [m, rad] of the grasp point
        in the flange frame, sent with ``setTcp``; ``None`` keeps the TCP set on the pendant.
    max_linear_speed
        norm limit on the commanded linear velocity [m/s].
    max_angular_speed
        norm limit on the commanded angular velocity [rad/s].
    max_acceleration
        limit on the ``speedL`` acceleration while speeding up [m/s²]
        (the controller's ``a_max``, 2 m/s² by default).
    stop_deceleration
        deceleration of ``speedStop``, and the limit on the ``speedL``
        acceleration while slowing down [m/s²] (the controller's ``halt_deceleration``, 10
        m/s², is a fast stop that must not be softened here).
    stop_settle_s
        how long :meth:`disconnect` waits for standstill before ``stopScript`` [s].
    still_speed
        TCP speed below which the robot counts as still [m/s].
    watchdog_min_frequency
        ur_rtde watchdog [Hz]: the controller stops the control script
        when no RTDE input arrives for ``1/watchdog_min_frequency`` s (the Python process
        died or hung); 0 disables it (not allowed with a patient, see docs/robot.md).
    max_period_gap_s
        a gap between two loop periods longer than this [s] is a missed
        deadline: the backend reports a fault and the runtime halts.
    force_sign
        +1 when ``getActualTCPForce`` reports the force applied **on** the tool (the
        patient's force on the robot, our convention); -1 to flip it. Check it during
        commissioning (docs/robot.md).
    rt_priority
        real-time priority of ur_rtde's threads (0 = default scheduling).
    loop_backstop_s
        while the arm is commanded, a ur_rtde call that has not returned after
        this long [s] ends the process (SIGALRM, default action): ur_rtde holds the GIL
        while it blocks (a reconnect after a dropped connection: docs/robot.md, "What the
        real client showed", 3), and the controller's watchdog has stopped the arm long
        before; 0 disables it.
    """

    host: str
    frequency: float = 500.0
    connect_timeout_s: float = 3.0
    construct_timeout_s: float = 6.0
    connect_backstop_s: float = 2.0
    handle_mass_kg: float = 0.0
    handle_cog_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    tcp_in_flange: tuple[float, float, float, float, float, float] | None = None
    max_linear_speed: float = 0.25
    max_angular_speed: float = 0.8
    max_acceleration: float = 2.0
    stop_deceleration: float = 10.0
    stop_settle_s: float = 1.0
    still_speed: float = 0.005
    watchdog_min_frequency: float = 20.0
    max_period_gap_s: float = 0.02
    force_sign: float = 1.0
    rt_priority: int = 0
    loop_backstop_s: float = 10.0

    def __post_init__(self) -> None:
        if not isinstance(self.host, str) or not self.host.strip():
            raise ParameterError(
                "UrConfig.host: expected the robot's IP address, got an empty value"
            )
        object.__setattr__(self, "host", check_host(self.host, "UrConfig.host"))
        for name in (
            "frequency",
            "connect_timeout_s",
            "construct_timeout_s",
            "max_linear_speed",
            "max_angular_speed",
            "max_acceleration",
            "stop_deceleration",
            "stop_settle_s",
            "still_speed",
            "max_period_gap_s",
        ):
            _positive(name, getattr(self, name))
        if self.frequency > 500.0:
            raise ParameterError(f"UrConfig.frequency: at most 500 Hz, got {self.frequency:g}")
        if not (math.isfinite(self.connect_backstop_s) and self.connect_backstop_s >= 0):
            raise ParameterError(
                f"UrConfig.connect_backstop_s: expected >= 0, got {self.connect_backstop_s!r}"
            )
        if not (math.isfinite(self.handle_mass_kg) and 0.0 <= self.handle_mass_kg <= 5.0):
            raise ParameterError(
                f"UrConfig.handle_mass_kg: expected 0..5 kg (UR5e payload), got {self.handle_mass_kg!r}"
            )
        cog = np.asarray(self.handle_cog_m, dtype=float)
        if cog.shape != (3,) or not np.all(np.isfinite(cog)):
            raise ParameterError(f"UrConfig.handle_cog_m: expected 3 finite numbers [m], got {cog}")
        if self.tcp_in_flange is not None:
            tcp = np.asarray(self.tcp_in_flange, dtype=float)
            if tcp.shape != (6,) or not np.all(np.isfinite(tcp)):
                raise ParameterError(
                    f"UrConfig.tcp_in_flange: expected a UR pose of 6 finite numbers, got {tcp}"
                )
        ceilings = (
            ("max_linear_speed", MAX_LINEAR_SPEED_CEILING, "m/s"),
            ("max_angular_speed", MAX_ANGULAR_SPEED_CEILING, "rad/s"),
            ("max_acceleration", MAX_ACCELERATION_CEILING, "m/s²"),
            ("stop_deceleration", MAX_DECELERATION_CEILING, "m/s²"),
        )
        for name, ceiling, unit in ceilings:
            if getattr(self, name) > ceiling:
                raise ParameterError(
                    f"UrConfig.{name}: {getattr(self, name):g} {unit} exceeds the ceiling {ceiling:g} {unit}"
                )
        wd = self.watchdog_min_frequency
        if not (math.isfinite(wd) and (wd == 0.0 or 1.0 <= wd <= self.frequency)):
            raise ParameterError(
                f"UrConfig.watchdog_min_frequency: expected 0 (off) or 1..{self.frequency:g} Hz, got {wd!r}"
            )
        if not (
            math.isfinite(self.loop_backstop_s)
            and (self.loop_backstop_s == 0.0 or 1.0 <= self.loop_backstop_s <= 600.0)
        ):
            raise ParameterError(
                f"UrConfig.loop_backstop_s: expected 0 (off) or 1..600 s, got {self.loop_backstop_s!r}"
            )
        if self.force_sign not in (1.0, -1.0):
            raise ParameterError(f"UrConfig.force_sign: expected +1 or -1, got {self.force_sign!r}")

    @property
    def period(self) -> float:
        """Control period [s]."""
        return 1.0 / self.frequency

    def scaled(self, speed_factor: float) -> UrConfig:
        """A copy with the speed and acceleration limits multiplied by ``speed_factor`` ∈ (0, 1]
        (the reduced-speed first run)."""
        if not (math.isfinite(speed_factor) and 0.0 < speed_factor <= 1.0):
            raise ParameterError(f"speed factor: expected a number in (0, 1], got {speed_factor!r}")
        return replace(
            self,
            max_linear_speed=self.max_linear_speed * speed_factor,
            max_angular_speed=self.max_angular_speed * speed_factor,
            max_acceleration=self.max_acceleration * speed_factor,
        )
