"""The controller's side of ur_rtde's control script, in Python, moving the MuJoCo UR5e.

ur_rtde 1.6.5 uploads a URScript program (``def rtde_control(): ... end``, about 42 kB) to the
script port and then talks to it only through RTDE registers. The emulator cannot run URScript;
:class:`EmulatedController` implements what that program's main loop does, once per 2 ms
period (read from the script the client uploads, tests/backends/test_ur_emulator*.py):

* the command id is ``input_int_register_0`` (plus the register offset the client injected into
  the script: 0, or 24 with the upper range), arguments ``input_double_register_0..``;
* ``output_int_register_0`` is 1 (ready) or 2 (done). *Real-time* commands (speedL 10, servoJ 11,
  ...) are executed every period while they stay in the register and leave it at 1; any other
  command runs once, sets 2, and the script waits for the client to clear the register (0) before
  it says ready again; 255 ends the program (``stopScript``);
* the commands the backend uses: speedL (10: ``speedl(xd, a, t)`` re-issued every period, so the
  speed holds until the next command), speedStop (15: ``stopl(a)``), zeroFtSensor (8),
  setPayload (17), setTcp (29), setWatchdog (35: ``rtde_set_watchdog(input_int_register_0, f,
  "stop")``: the program stops when that register is not written for ``1/f`` s), protective stop
  (31); the watchdog kick is any package that writes ``input_int_register_0``.

Controller state outside the script: runtime state (STOPPED / PLAYING), safety mode and its
status bits (a protective stop stops the program and the arm; it is cleared on the dashboard
after 5 s, as on PolyScope 5), robot mode RUNNING, payload, TCP offset, and the faults
injected on command (:data:`FAULTS`).
"""

from __future__ import annotations

import logging
import math
import threading
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from rehablfd.backends.mujoco_ur5e import MujocoUR5eBackend
from rehablfd.errors import ParameterError
from rehablfd.geometry import quaternion as quat

log = logging.getLogger(__name__)

RUNTIME_STOPPED = 1
RUNTIME_PLAYING = 2
SAFETY_NORMAL = 1
SAFETY_PROTECTIVE_STOP = 3
ROBOT_MODE_RUNNING = 7

READY = 1
DONE = 2

CMD_ZERO_FT = 8
CMD_SPEEDL = 10
CMD_SPEED_STOP = 15
CMD_SET_PAYLOAD = 17
CMD_SET_TCP = 29
CMD_PROTECTIVE_STOP = 31
CMD_SET_WATCHDOG = 35
CMD_STOP_SCRIPT = 255
#: commands the script executes every period and answers with READY (its main loop's list)
REALTIME_CMDS = frozenset({24, 11, 9, 10, 6, 25, 26, 27, 38, 58, 66, 67, 68, 69, 70, 71})
#: commands implemented here; any other one stops the program with a text message
IMPLEMENTED_CMDS = frozenset(
    {
        CMD_ZERO_FT,
        CMD_SPEEDL,
        CMD_SPEED_STOP,
        CMD_SET_PAYLOAD,
        CMD_SET_TCP,
        CMD_PROTECTIVE_STOP,
        CMD_SET_WATCHDOG,
        CMD_STOP_SCRIPT,
    }
)

#: faults on command (see :meth:`EmulatedController.inject`)
FAULTS = ("drop", "script-stop", "protective-stop", "silent", "ft-drift", "late")

#: PolyScope refuses to unlock a protective stop earlier than this after it occurred [s]
PROTECTIVE_UNLOCK_DELAY_S = 5.0
#: deceleration of the arm when the program stops (stop category 2 of a program stop) [m/s²]
PROGRAM_STOP_DECELERATION = 10.0

#: robot_status_bits: power on, program running; safety_status_bits: normal, protective stop
ROBOT_STATUS_POWER_ON = 1 << 0
ROBOT_STATUS_PROGRAM_RUNNING = 1 << 1
SAFETY_STATUS_NORMAL = 1 << 0
SAFETY_STATUS_PROTECTIVE = 1 << 2


@dataclass
class ProgramState:
    """The uploaded control program while it runs (its URScript globals that matter here)."""

    int_offset: int = 0
    float_offset: int = 0
    executing: bool = False
    speeding: bool = False
    speed_target: np.ndarray = field(default_factory=lambda: np.zeros(6))
    speed_acceleration: float = 0.5
    speed_time: float = 0.0
    watchdog_hz: float = 0.0
    start_tick: int = 0


@dataclass
class FaultState:
    silent: bool = False
    late_until_tick: int = -1
    drift_rate_n_per_s: float = 0.0
    #: controller timestamp [s] the drift counts from (the injection or the last zeroing; NaN: none)
    drift_since_s: float = math.nan
    drop_requested: bool = False


@dataclass
class Stats:
    """Counts the emulator keeps (``rehab bench robot`` and the tests read them)."""

    ticks: int = 0
    speedl_periods: int = 0
    commands: dict[int, int] = field(default_factory=dict)
    bad_packages: int = 0
    watchdog_stops: int = 0
    programs_started: int = 0
    first_speedl_tick: int = -1
    #: controller timestamp of the period that executed the first speedL [s] (NaN before)
    first_speedl_stamp: float = math.nan


class EmulatedController:
    """Registers, runtime and safety state, the script's command loop; one :meth:`tick` per period.

    Args:
        backend: the MuJoCo UR5e (its world already reset where the arm starts); the controller
            connects it.
        boot_time_s: controller timestamp at the first tick [s] (a UR counts from its boot).
        on_period: called after every tick with the controller (e.g. the simulated patient's
            view of the exercise), under the controller's lock.
    """

    def __init__(
        self,
        backend: MujocoUR5eBackend,
        boot_time_s: float = 1000.0,
        on_period: Callable[[EmulatedController], None] | None = None,
    ) -> None:
        self.backend = backend
        self.period = float(backend.period)
        self.boot_time_s = float(boot_time_s)
        self.on_period = on_period
        self.lock = threading.RLock()
        self.inputs: dict[str, float | int] = {}
        self.input_ticks: dict[str, int] = {}
        self.out_int = [0] * 48
        self.out_double = [0.0] * 48
        self.runtime_state = RUNTIME_STOPPED
        self.safety_mode = SAFETY_NORMAL
        self.robot_mode = ROBOT_MODE_RUNNING
        self.protective_since_tick = -1
        self.skipped = 0
        self.program: ProgramState | None = None
        self.pending_program: tuple[int, int, int] | None = None  # (start tick, int, float offset)
        self.payload_mass = 0.0
        self.payload_cog = (0.0, 0.0, 0.0)
        self.tcp_offset = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
        self.faults = FaultState()
        self.stats = Stats()
        self.messages: list[str] = []  # text messages for the RTDE clients, oldest first
        self.program_start_delay_ticks = 25  # 50 ms to "compile" the script
        self._q_sign = quat.IDENTITY.copy()
        backend.connect()
        self._snapshot: dict[str, object] = {}
        self._refresh_snapshot()

    # -- time --------------------------------------------------------------------------------
    @property
    def timestamp(self) -> float:
        return self.boot_time_s + (self.stats.ticks + self.skipped) * self.period

    def skip_periods(self, n: int) -> None:
        """The period thread fell ``n`` periods behind real time: the timestamp jumps by them."""
        with self.lock:
            self.skipped += int(n)

    def _after(self, ticks_ago: int) -> float:
        return (self.stats.ticks - ticks_ago) * self.period

    # -- inputs from RTDE --------------------------------------------------------------------
    def write_inputs(self, values: dict[str, object]) -> None:
        """An input data package arrived (ignored while the controller is silent)."""
        with self.lock:
            if self.faults.silent:
                return
            for name, v in values.items():
                self.inputs[name] = v  # type: ignore[assignment]
                self.input_ticks[name] = self.stats.ticks

    def _in_int(self, i: int) -> int:
        off = self.program.int_offset if self.program else 0
        return int(self.inputs.get(f"input_int_register_{i + off}", 0))

    def _in_double(self, i: int) -> float:
        off = self.program.float_offset if self.program else 0
        return float(self.inputs.get(f"input_double_register_{i + off}", 0.0))

    def _write_int(self, i: int, v: int) -> None:
        off = self.program.int_offset if self.program else 0
        self.out_int[i + off] = int(v)

    # -- the program -------------------------------------------------------------------------
    def load_program(self, int_offset: int, float_offset: int) -> None:
        """A complete program arrived on the script port: it replaces any running one and starts
        after the compile delay, unless the robot is in a safety stop (then it does not start)."""
        with self.lock:
            if self.program is not None:
                self._end_program("replaced by a new program")
            if self.safety_mode != SAFETY_NORMAL:
                self._message("program not started: the robot is in a protective stop")
                return
            self.pending_program = (
                self.stats.ticks + self.program_start_delay_ticks,
                int_offset,
                float_offset,
            )

    def _start_program(self, int_offset: int, float_offset: int) -> None:
        self.program = ProgramState(int_offset, float_offset, start_tick=self.stats.ticks)
        self.runtime_state = RUNTIME_PLAYING
        self.stats.programs_started += 1
        self._write_int(2, 0)
        self._write_int(0, READY)  # signal_ready() before the main loop
        self._message("RTDE Control Script Loaded (emulated)")

    def _end_program(self, why: str) -> None:
        prog = self.program
        self.program = None
        self.runtime_state = RUNTIME_STOPPED
        if prog is not None and self.safety_mode == SAFETY_NORMAL:
            self.backend.send(np.zeros(6), PROGRAM_STOP_DECELERATION)  # the arm stops with it
        self.out_int[0 + (prog.int_offset if prog else 0)] = 0
        self._message(f"RTDE Control Script Terminated ({why})")
        log.info("control program ended: %s", why)

    def stop_program(self, why: str) -> bool:
        """Dashboard ``stop`` or the script-stop fault: True when a program was running."""
        with self.lock:
            self.pending_program = None
            if self.program is None:
                return False
            self._end_program(why)
            return True

    def _message(self, text: str) -> None:
        self.messages.append(text)
        del self.messages[:-50]

    # -- safety ------------------------------------------------------------------------------
    def protective_stop(self, why: str) -> None:
        with self.lock:
            if self.safety_mode == SAFETY_PROTECTIVE_STOP:
                return
            self.safety_mode = SAFETY_PROTECTIVE_STOP
            self.protective_since_tick = self.stats.ticks
            self.backend.stop()
            self._message(f"protective stop: {why}")
            if self.program is not None:
                self._end_program("protective stop")
            log.warning("protective stop: %s", why)

    def unlock_protective_stop(self) -> str:
        """The dashboard's answer to ``unlock protective stop``."""
        with self.lock:
            if self.safety_mode != SAFETY_PROTECTIVE_STOP:
                return "Protective stop releasing"
            if self._after(self.protective_since_tick) < PROTECTIVE_UNLOCK_DELAY_S:
                return (
                    "Cannot unlock protective stop until 5s after occurrence. Always inspect cause "
                    "of protective stop before unlocking"
                )
            self.backend.clear_fault()
            self.safety_mode = SAFETY_NORMAL
            self.protective_since_tick = -1
            return "Protective stop releasing"

    # -- faults on command -------------------------------------------------------------------
    def inject(self, kind: str, value: float | None = None) -> None:
        """Inject a fault: ``drop`` (every connection closed once), ``script-stop`` (the program
        stops, as from the pendant), ``protective-stop``, ``silent`` (no more data out, inputs
        unseen), ``ft-drift`` (the F/T offset grows by ``value`` N/s along base z, default 5),
        ``late`` (no data for ``value`` s, default 0.1, then the stream resumes)."""
        with self.lock:
            if kind == "drop":
                self.faults.drop_requested = True
            elif kind == "script-stop":
                self.stop_program("stopped on the teach pendant (emulated fault)")
            elif kind == "protective-stop":
                self.protective_stop("emulated fault")
            elif kind == "silent":
                self.faults.silent = True
            elif kind == "ft-drift":
                self.faults.drift_rate_n_per_s = 5.0 if value is None else float(value)
                self.faults.drift_since_s = self.timestamp
            elif kind == "late":
                seconds = 0.1 if value is None else float(value)
                self.faults.late_until_tick = self.stats.ticks + max(
                    1, round(seconds / self.period)
                )
            else:
                raise ParameterError(
                    f"emulator fault: unknown {kind!r}, expected one of {', '.join(FAULTS)}"
                )
            log.warning("fault injected: %s", kind)

    def sends_data(self) -> bool:
        """Whether data packages go out this period (not while silent or late)."""
        f = self.faults
        return not f.silent and self.stats.ticks >= f.late_until_tick

    # -- one period --------------------------------------------------------------------------
    def tick(self) -> None:
        """One 2 ms period: the script's loop iteration, the watchdog, the physics, the outputs."""
        with self.lock:
            ticks = self.stats.ticks
            if self.pending_program is not None and ticks >= self.pending_program[0]:
                _, io, fo = self.pending_program
                self.pending_program = None
                self._start_program(io, fo)
            if self.program is not None:
                self._script_iteration()
            if self.program is not None:
                self._check_watchdog()
            if self.program is not None and self.program.speeding:
                self.backend.send(self.program.speed_target, self.program.speed_acceleration)
                self.stats.speedl_periods += 1
            self.backend.wait_period()
            fault = self.backend.read().fault
            if fault and self.safety_mode == SAFETY_NORMAL:
                self.protective_stop(fault)
            self.stats.ticks += 1
            if self.on_period is not None:
                self.on_period(self)
            self._refresh_snapshot()

    def _script_iteration(self) -> None:
        prog = self.program
        assert prog is not None
        cmd = self._in_int(0)
        if cmd in REALTIME_CMDS:
            self._process(cmd)
            if self.program is not None:
                self._write_int(0, READY)
        elif cmd == 0:
            prog.executing = False
            self._write_int(0, READY)
        elif not prog.executing:
            keep = self._process(cmd)
            if self.program is not None:
                prog.executing = True
                if keep:
                    self._write_int(0, DONE)
            if not keep and self.program is not None:
                self._end_program("stopScript")

    def _process(self, cmd: int) -> bool:
        """process_cmd(cmd) of the script; False ends the program."""
        prog = self.program
        assert prog is not None
        self.stats.commands[cmd] = self.stats.commands.get(cmd, 0) + 1
        if cmd == CMD_SPEEDL:
            prog.speed_target = np.array([self._in_double(i) for i in range(6)])
            prog.speed_acceleration = self._in_double(6)
            prog.speed_time = self._in_double(7)
            if not prog.speeding:
                prog.speeding = True
                if self.stats.first_speedl_tick < 0:
                    self.stats.first_speedl_tick = self.stats.ticks
                    self.stats.first_speedl_stamp = self.timestamp
        elif cmd == CMD_SPEED_STOP:
            prog.speeding = False
            self.backend.send(np.zeros(6), self._in_double(0))
        elif cmd == CMD_ZERO_FT:
            self.backend.zero_ft_sensor()
            self.faults.drift_since_s = (
                self.timestamp if self.faults.drift_rate_n_per_s else math.nan
            )
        elif cmd == CMD_SET_PAYLOAD:
            self.payload_mass = self._in_double(0)
            cog = tuple(self._in_double(i) for i in (1, 2, 3))
            if any(cog):  # a zero cog keeps the current one (the script's get_target_payload_cog)
                self.payload_cog = cog  # type: ignore[assignment]
        elif cmd == CMD_SET_TCP:
            self.tcp_offset = tuple(self._in_double(i) for i in range(6))  # type: ignore[assignment]
        elif cmd == CMD_SET_WATCHDOG:
            prog.watchdog_hz = self._in_double(0)
        elif cmd == CMD_PROTECTIVE_STOP:
            self.protective_stop("protective_stop() from the program")
            return True
        elif cmd == CMD_STOP_SCRIPT:
            self._message("Received stop script!")
            return False
        else:
            self._message(f"command {cmd} is not emulated: the program stops")
            self._end_program(f"command {cmd} is not emulated")
            return True
        return True

    def _check_watchdog(self) -> None:
        prog = self.program
        assert prog is not None
        if prog.watchdog_hz <= 0:
            return
        name = f"input_int_register_{prog.int_offset}"
        last = self.input_ticks.get(name, prog.start_tick)
        if self._after(last) > 1.0 / prog.watchdog_hz:
            self.stats.watchdog_stops += 1
            self._end_program(
                f"RTDE watchdog: {name} not updated for {self._after(last) * 1e3:.0f} ms "
                f"(minimum {prog.watchdog_hz:g} Hz)"
            )

    # -- outputs -----------------------------------------------------------------------------
    def _refresh_snapshot(self) -> None:
        r = self.backend.read()
        q = np.asarray(r.tcp_quaternion, dtype=float)
        pose = [*np.asarray(r.tcp_position, dtype=float).tolist(), *quat.to_rotvec(q).tolist()]
        wrench = np.asarray(r.wrench, dtype=float).copy()
        f = self.faults
        if f.drift_rate_n_per_s and math.isfinite(f.drift_since_s):
            # on the controller's clock, as a sensor drifts in real time (periods skipped included)
            wrench[2] += f.drift_rate_n_per_s * (self.timestamp - f.drift_since_s)
        world = self.backend.world
        qj = world.robot_q().tolist()
        qdj = world.robot_qd().tolist()
        running = self.runtime_state == RUNTIME_PLAYING
        robot_bits = ROBOT_STATUS_POWER_ON | (ROBOT_STATUS_PROGRAM_RUNNING if running else 0)
        safety_bits = (
            SAFETY_STATUS_PROTECTIVE
            if self.safety_mode == SAFETY_PROTECTIVE_STOP
            else SAFETY_STATUS_NORMAL
        )
        target = (
            self.program.speed_target.tolist()
            if self.program and self.program.speeding
            else [0.0] * 6
        )
        snap: dict[str, object] = {
            "timestamp": self.timestamp,
            "actual_q": qj,
            "target_q": qj,
            "actual_qd": qdj,
            "target_qd": qdj,
            "actual_TCP_pose": pose,
            "target_TCP_pose": pose,
            "actual_TCP_speed": np.asarray(r.tcp_twist, dtype=float).tolist(),
            "target_TCP_speed": target,
            "actual_TCP_force": wrench.tolist(),
            "ft_raw_wrench": wrench.tolist(),
            "robot_mode": self.robot_mode,
            "safety_mode": self.safety_mode,
            "runtime_state": self.runtime_state,
            "robot_status_bits": robot_bits,
            "safety_status_bits": safety_bits,
            "speed_scaling": 1.0,
            "target_speed_fraction": 1.0,
            "payload": self.payload_mass,
            "payload_cog": list(self.payload_cog),
            "actual_main_voltage": 48.0,
            "actual_robot_voltage": 48.0,
            "joint_temperatures": [30.0] * 6,
            "joint_mode": [253] * 6,  # JOINT_RUNNING_MODE
            "actual_execution_time": 0.2,
        }
        for i in range(48):
            snap[f"output_int_register_{i}"] = self.out_int[i]
            snap[f"output_double_register_{i}"] = self.out_double[i]
        self._snapshot = snap

    def snapshot(self) -> dict[str, object]:
        """The output values of the last period (unknown names read as zeros of their type)."""
        with self.lock:
            return self._snapshot


def zero_of(rtde_type: str) -> object:
    """The zero value of an RTDE type (outputs the emulator does not model)."""
    if rtde_type == "VECTOR6D":
        return [0.0] * 6
    if rtde_type == "VECTOR3D":
        return [0.0] * 3
    if rtde_type in ("VECTOR6INT32", "VECTOR6UINT32"):
        return [0] * 6
    if rtde_type == "DOUBLE":
        return 0.0
    return 0


def is_finite_pose(values: list[float]) -> bool:
    return all(math.isfinite(v) for v in values)
