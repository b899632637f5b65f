"""The real UR5e (e-Series) through ur_rtde 1.6.5: the :class:`~rehablfd.backends.base.Backend`
that moves a robot attached to a person's arm.

What it does, and where (docs/robot.md has the operator's side):

* **Connect with a deadline** (:mod:`rehablfd.backends.ur5e.connect`): socket probes of the
  controller's ports, then each ur_rtde constructor in a worker thread with a deadline and a
  hard backstop — a stalled robot never keeps the user waiting.
* **Reading** (``RTDEReceiveInterface``): TCP pose (rotation vector → w-x-y-z quaternion, kept
  sign-continuous), TCP twist and TCP wrench, all on base axes; the safety mode, the robot
  mode, both connections and the control script are checked every period, and any problem
  becomes a **sticky fault** on which the backend stops the robot itself (``speedStop``).
* **Commanding** (``RTDEControlInterface.speedL``, no lookahead delay unlike ``servoL``): the
  twist is clipped to the configured norms before it is sent, and :meth:`UrRtdeBackend.send`
  returns what was sent; non-finite twists are never forwarded.
* **Pacing** (``initPeriod`` / ``waitPeriod``): a gap between periods longer than
  ``max_period_gap_s`` is a missed deadline, hence a fault.
* **Watchdog**: armed (``setWatchdog``) just before the first motion command; from then on every
  ``speedL`` or ``kickWatchdog`` feeds it, and the controller stops the control script by itself
  when the Python process dies or hangs for ``1 / watchdog_min_frequency`` s.
* **Every exit path stops the robot**: ``stop()`` (``speedStop``, never raises), ``disconnect()``
  (stop, wait for standstill, ``stopScript``, disconnect both interfaces; idempotent), and the
  context manager calls both on any exit, exceptions and ``KeyboardInterrupt`` included.

The two RTDE interfaces come from injectable factories, so that tests replace ur_rtde *at the
Python boundary only* (tests/backends/fake_rtde.py); the default factories import ur_rtde.
Nothing here has been run against a real UR5e or URSim; see docs/robot.md.
"""

from __future__ import annotations

import gc
import logging
import math
import signal
import time
from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rehablfd.backends.base import RobotReading, StopOnExit
from rehablfd.backends.ur5e.config import (
    ROBOT_MODE_RUNNING,
    SAFETY_MODES_OK,
    UrConfig,
    robot_mode_name,
    safety_mode_name,
)
from rehablfd.backends.ur5e.connect import call_with_deadline, probe_controller
from rehablfd.backends.ur5e.conversions import pose_from_ur
from rehablfd.backends.ur5e.interfaces import (
    ControlFactory,
    ReceiveFactory,
    RtdeControl,
    RtdeReceive,
    ur_rtde_control,
    ur_rtde_receive,
)
from rehablfd.errors import HardwareError, ParameterError
from rehablfd.geometry import quaternion as quat

Array = NDArray[np.float64]
log = logging.getLogger(__name__)

__all__ = [
    "ControlFactory",
    "ReceiveFactory",
    "RtdeControl",
    "RtdeReceive",
    "UrConfig",
    "UrRtdeBackend",
    "clip_twist",
    "ur_rtde_control",
    "ur_rtde_receive",
]


def clip_twist(twist: ArrayLike, max_linear: float, max_angular: float) -> Array:
    """Scale the linear and angular parts of a twist (6,) down to their norm limits, keeping
    their directions [m/s, rad/s]. A non-finite twist becomes zero."""
    t = np.array(twist, dtype=float)
    if not np.all(np.isfinite(t)):
        return np.zeros(6)
    for part, limit in ((slice(0, 3), max_linear), (slice(3, 6), max_angular)):
        norm = float(np.linalg.norm(t[part]))
        if norm > limit:
            t[part] *= limit / norm
    return t


def _controller_stop(safety_mode: int, program_running: bool) -> str | None:
    """What stopped the controller, from its safety mode and program state; None while it runs."""
    if safety_mode not in SAFETY_MODES_OK:
        return f"robot safety mode {safety_mode_name(safety_mode)} (protective or emergency stop)"
    if not program_running:
        return "control script stopped on the controller (pendant stop or watchdog)"
    return None


class UrRtdeBackend(StopOnExit):
    """A UR5e driven by ``speedL`` at ``config.frequency`` (see the module docstring).

    Args:
        config: host, limits, payload, watchdog.
        control_factory: builds the control interface (default: ur_rtde's).
        receive_factory: builds the receive interface (default: ur_rtde's).
        probe: probe the controller's ports before constructing; ``None`` = only with the
            default factories (a stand-in has no ports).
        clock: monotonic clock [s] used for the missed-deadline check and the stop settle wait.
        sleep: sleep function [s] for the settle wait.
    """

    def __init__(
        self,
        config: UrConfig,
        control_factory: ControlFactory = ur_rtde_control,
        receive_factory: ReceiveFactory = ur_rtde_receive,
        probe: bool | None = None,
        clock: Callable[[], float] = time.monotonic,
        sleep: Callable[[float], None] = time.sleep,
    ) -> None:
        self.config = config
        self.period = config.period
        self._control_factory = control_factory
        self._receive_factory = receive_factory
        self._probe = (
            probe
            if probe is not None
            else (control_factory is ur_rtde_control and receive_factory is ur_rtde_receive)
        )
        self._clock = clock
        self._sleep = sleep
        self._ctrl: RtdeControl | None = None
        self._recv: RtdeReceive | None = None
        self._fault = ""
        #: the link to the controller is lost or frozen: no blocking ur_rtde call is made any more
        self.link_lost = False
        self._watchdog_armed = False
        self._backstop_armed = False
        self._streaming = False
        self._fed_this_period = False
        self._t_cycle: Any = None
        self._last_mark = 0.0
        self._q_prev = quat.IDENTITY.copy()
        self._last: RobotReading | None = None
        self._last_sent = np.zeros(6)
        self._last_stamp = math.nan
        self._stamp_mark = 0.0
        #: periods that took longer than 1.5 × period since connect()
        self.overruns = 0
        #: errors swallowed by stop()/disconnect() (they must not raise), newest last
        self.cleanup_errors: list[str] = []

    # -- connection -------------------------------------------------------------------------

    @property
    def connected(self) -> bool:
        """True between a successful :meth:`connect` and :meth:`disconnect`."""
        return self._ctrl is not None and self._recv is not None

    @property
    def fault(self) -> str:
        """The sticky fault ("" when none); cleared only by reconnecting."""
        return self._fault

    def connect(self) -> None:
        """Reach the controller, check it is ready, set payload and TCP. Idempotent.

        Raises:
            HardwareError: unreachable, stalled, not running, or in a safety stop; the message
                names the host and what failed. Nothing is left connected on failure.
        """
        if self.connected:
            return
        cfg = self.config
        if self._probe:
            probe_controller(cfg.host, cfg.connect_timeout_s)
        backstop = cfg.connect_backstop_s
        recv = call_with_deadline(
            lambda: self._receive_factory(cfg),
            f"RTDEReceiveInterface({cfg.host})",
            cfg.construct_timeout_s,
            backstop,
            on_late_result=lambda r: r.disconnect(),
        )
        try:
            # a robot that cannot run ur_rtde's script would make the control constructor wait
            # for it: refuse on the receive interface's safety and robot modes first
            _check_modes(recv, cfg.host)
            ctrl = call_with_deadline(
                lambda: self._control_factory(cfg),
                f"RTDEControlInterface({cfg.host})",
                cfg.construct_timeout_s,
                backstop,
                on_late_result=_abandon_control,
            )
        except BaseException:
            _quietly(recv.disconnect)
            raise
        self._ctrl, self._recv = ctrl, recv
        self._fault = ""
        self.link_lost = False
        self._watchdog_armed = self._streaming = False
        self._last_stamp = math.nan
        self.overruns = 0
        try:
            self._check_ready()
            if cfg.tcp_in_flange is not None and not ctrl.setTcp(
                [float(v) for v in cfg.tcp_in_flange]
            ):
                raise HardwareError(
                    f"UR controller at {cfg.host} rejected setTcp({list(cfg.tcp_in_flange)})"
                )
            if not ctrl.setPayload(float(cfg.handle_mass_kg), [float(v) for v in cfg.handle_cog_m]):
                raise HardwareError(
                    f"UR controller at {cfg.host} rejected setPayload({cfg.handle_mass_kg:g} kg, "
                    f"{list(cfg.handle_cog_m)} m)"
                )
            self._t_cycle = ctrl.initPeriod()
            self._last_mark = self._clock()
            self._last = self._read_now()
            if self._fault:
                raise HardwareError(self._fault)
        except BaseException:
            self.disconnect()
            raise

    def _check_ready(self) -> None:
        recv, ctrl = self._require()
        host = self.config.host
        _check_modes(recv, host)
        if not ctrl.isProgramRunning():
            raise HardwareError(
                f"the ur_rtde control script is not running on {host}: is the robot in remote control?"
            )

    def disconnect(self) -> None:
        """Stop, wait (at most ``stop_settle_s``) for standstill, end the control script and
        close both interfaces. Idempotent; never raises (problems go to ``cleanup_errors``)."""
        if self._ctrl is None and self._recv is None:
            return
        try:
            self.stop()
            self._wait_until_still()
        finally:
            ctrl, recv = self._ctrl, self._recv
            self._ctrl = self._recv = None
            self._watchdog_armed = self._streaming = False
            if self.link_lost:
                self._note_link_lost("stopScript and disconnect")
                _abandon(ctrl, recv)
            else:
                if ctrl is not None:
                    self._quiet("stopScript", ctrl.stopScript)
                    self._quiet("control disconnect", ctrl.disconnect)
                if recv is not None:
                    self._quiet("receive disconnect", recv.disconnect)

    def _wait_until_still(self) -> None:
        if self._recv is None or self.link_lost:
            return
        ctrl = self._ctrl
        end = self._clock() + self.config.stop_settle_s
        while self._clock() < end:
            if self._watchdog_armed and ctrl is not None:
                self._quiet("kickWatchdog", ctrl.kickWatchdog)
            try:
                speed = np.asarray(self._recv.getActualTCPSpeed(), dtype=float)
            except Exception as exc:  # noqa: BLE001 - best effort while stopping
                self.cleanup_errors.append(f"reading speed while stopping: {exc}")
                return
            if speed.shape == (6,) and float(np.linalg.norm(speed[:3])) < self.config.still_speed:
                return
            self._sleep(self.period)
        self.cleanup_errors.append(
            f"TCP not still {self.config.stop_settle_s:g} s after speedStop; ending the script anyway"
        )

    # -- the loop ---------------------------------------------------------------------------

    def zero_ft_sensor(self) -> None:
        """Zero the wrist F/T sensor (``zeroFtSensor``); the handle must be unloaded and the robot
        still.

        Raises:
            HardwareError: not connected, faulted, moving, or the controller refused.
        """
        recv, ctrl = self._require()
        if self._fault:
            raise HardwareError(f"cannot zero the F/T sensor: {self._fault}")
        speed = float(np.linalg.norm(np.asarray(recv.getActualTCPSpeed(), dtype=float)[:3]))
        if speed >= self.config.still_speed:
            raise HardwareError(
                f"refusing to zero the F/T sensor while the TCP moves at {speed:.3f} m/s: stop first"
            )
        if not ctrl.zeroFtSensor():
            raise HardwareError(f"UR controller at {self.config.host} rejected zeroFtSensor()")

    def read(self) -> RobotReading:
        """One sample, base frame; ``fault`` is set (and the robot stopped) on any problem.

        Raises:
            HardwareError: only when called before :meth:`connect`.
        """
        self._require()
        reading = self._read_now()
        self._last = reading
        return reading

    def _why_rejected(self) -> str:
        """Why the controller refused speedL, named from its safety mode and program state where
        they already show it (they arrive on the receive connection, the refusal on the control
        one, so the reason may not be visible yet)."""
        recv, ctrl = self._require()
        try:
            reason = _controller_stop(int(recv.getSafetyMode()), bool(ctrl.isProgramRunning()))
        except Exception:  # noqa: BLE001 - the refusal is the fault; its reason is a courtesy
            reason = None
        return (
            f"speedL rejected: {reason}"
            if reason
            else "speedL rejected by the controller (script stopped?)"
        )

    def _read_now(self) -> RobotReading:
        recv, ctrl = self._require()
        try:
            pose = np.asarray(recv.getActualTCPPose(), dtype=float)
            twist = np.asarray(recv.getActualTCPSpeed(), dtype=float)
            wrench = np.asarray(recv.getActualTCPForce(), dtype=float) * self.config.force_sign
            stamp = float(recv.getTimestamp())
            safety = int(recv.getSafetyMode())
            scaling = float(recv.getSpeedScaling())
            links_ok = bool(recv.isConnected()) and bool(ctrl.isConnected())
            script_ok = bool(ctrl.isProgramRunning())
        except Exception as exc:  # noqa: BLE001 - ur_rtde raises RuntimeError on a lost link
            self._lose_link(f"lost connection to the UR5e at {self.config.host}: {exc}")
            return self._faulted_copy()
        stopped = _controller_stop(safety, script_ok)
        if not links_ok:
            self._lose_link(f"lost RTDE connection to the UR5e at {self.config.host}")
        elif stopped:
            self._set_fault(stopped)
        self._check_fresh(stamp)
        shapes_ok = pose.shape == (6,) and twist.shape == (6,) and wrench.shape == (6,)
        if (
            not shapes_ok
            or not (
                np.all(np.isfinite(pose))
                and np.all(np.isfinite(twist))
                and np.all(np.isfinite(wrench))
            )
            or not math.isfinite(stamp)
        ):
            self._set_fault("invalid data from the controller (wrong length or not finite)")
            return self._faulted_copy()
        position, q = pose_from_ur(pose)
        if float(q @ self._q_prev) < 0.0:
            q = -q  # keep the series sign-continuous across UR's rotation-vector flips near pi
        self._q_prev = q
        extra = {
            "safety_mode": float(safety),
            "speed_scaling": scaling,
            "overruns": float(self.overruns),
        }
        return RobotReading(stamp, position, q, twist, wrench, self._fault, extra)

    def _check_fresh(self, stamp: float) -> None:
        """The controller stamps its data at 500 Hz: a stamp that has not changed for longer than
        ``max_period_gap_s`` of our clock means the data stopped (a cable, a frozen link that
        ``isConnected`` does not see yet)."""
        now = self._clock()
        if stamp != self._last_stamp:
            self._last_stamp, self._stamp_mark = stamp, now
        elif now - self._stamp_mark > self.config.max_period_gap_s:
            self._lose_link(
                f"no new data from the UR5e at {self.config.host} for "
                f"{(now - self._stamp_mark) * 1e3:.0f} ms (controller stamp {stamp:.3f} s)"
            )

    def _faulted_copy(self) -> RobotReading:
        last = self._last
        if last is None:
            zeros = np.zeros(6)
            return RobotReading(
                0.0, np.zeros(3), quat.IDENTITY.copy(), zeros, zeros.copy(), self._fault
            )
        return RobotReading(
            last.stamp,
            last.tcp_position.copy(),
            last.tcp_quaternion.copy(),
            last.tcp_twist.copy(),
            last.wrench.copy(),
            self._fault,
            dict(last.extra),
        )

    def send(self, twist: ArrayLike, acceleration: float) -> Array:
        """Command a TCP twist (6,) [m/s, rad/s] on base axes through ``speedL``.

        The twist is clipped to ``max_linear_speed`` / ``max_angular_speed`` (norms, directions
        kept); the acceleration [m/s²] to ``max_acceleration`` while speeding up and to
        ``stop_deceleration`` while slowing down (a halt's fast stop is not softened). While
        faulted nothing is sent.

        Returns:
            The twist actually commanded (zeros when faulted or when ``twist`` is not finite).

        Raises:
            ParameterError: ``twist`` is not of shape (6,) (a programming error).
            HardwareError: called before :meth:`connect`.
        """
        _, ctrl = self._require()
        arr = np.asarray(twist, dtype=float)
        if arr.shape != (6,):
            raise ParameterError(f"twist: expected shape (6,), got {arr.shape}")
        if not np.all(np.isfinite(arr)):
            self._set_fault("non-finite twist commanded")
        if self._fault:
            return np.zeros(6)
        cfg = self.config
        sent = clip_twist(arr, cfg.max_linear_speed, cfg.max_angular_speed)
        acc = (
            float(acceleration)
            if math.isfinite(acceleration) and acceleration > 0
            else cfg.max_acceleration
        )
        slowing = float(np.linalg.norm(sent[:3])) < float(
            np.linalg.norm(self._last_sent[:3])
        ) or not np.any(sent)
        acc = min(acc, cfg.stop_deceleration if slowing else cfg.max_acceleration)
        try:
            if not self._watchdog_armed and cfg.watchdog_min_frequency > 0:
                if not ctrl.setWatchdog(cfg.watchdog_min_frequency):
                    self._set_fault(f"UR controller at {cfg.host} rejected setWatchdog()")
                    return np.zeros(6)
                self._watchdog_armed = True
            ok = ctrl.speedL([float(v) for v in sent], acc, 0.0)
        except Exception as exc:  # noqa: BLE001
            self._lose_link(f"speedL failed: {exc}")
            return np.zeros(6)
        if not ok:
            self._set_fault(self._why_rejected())
            return np.zeros(6)
        if not self._streaming:  # the deadline check starts with the first command of a motion
            self._last_mark = self._clock()
        self._arm_backstop()
        self._streaming = True
        self._fed_this_period = True
        self._last_sent = sent.copy()
        return sent

    def wait_period(self) -> None:
        """Feed the watchdog if nothing was sent, wait for the end of the period
        (``waitPeriod``), and check the gap since the previous period (missed deadline → fault)."""
        _, ctrl = self._require()
        try:
            if self._watchdog_armed and not self._fed_this_period and not self.link_lost:
                ctrl.kickWatchdog()
            ctrl.waitPeriod(self._t_cycle)
            now = self._clock()
            self._t_cycle = ctrl.initPeriod()
        except Exception as exc:  # noqa: BLE001
            self._lose_link(f"RTDE pacing failed: {exc}")
            return
        if self._streaming:
            self._arm_backstop()
        gap = now - self._last_mark
        self._last_mark = now
        self._fed_this_period = False
        if gap > 1.5 * self.period:
            self.overruns += 1
        if self._streaming and gap > self.config.max_period_gap_s:
            self._set_fault(
                f"missed deadline: {gap * 1e3:.1f} ms between periods while moving "
                f"(limit {self.config.max_period_gap_s * 1e3:.0f} ms)"
            )

    def stop(self) -> None:
        """``speedStop(stop_deceleration)``. Never raises an ``Exception`` (failures go to
        ``cleanup_errors``); a ``KeyboardInterrupt`` arriving during it retries the stop once
        and is then re-raised, so Ctrl-C still ends the program."""
        self._streaming = False
        self._last_sent = np.zeros(6)
        ctrl = self._ctrl
        if ctrl is None or self.link_lost:
            self._disarm_backstop()
            if ctrl is not None:
                self._note_link_lost("speedStop")
            return
        decel = self.config.stop_deceleration
        if self._backstop_armed:
            self._arm_backstop()  # a fresh window for speedStop itself
        try:
            self._quiet("speedStop", lambda: ctrl.speedStop(decel))
        except KeyboardInterrupt:
            self._quiet("speedStop (retry after Ctrl-C)", lambda: ctrl.speedStop(decel))
            raise
        finally:
            self._disarm_backstop()

    # -- helpers ----------------------------------------------------------------------------

    def _require(self) -> tuple[RtdeReceive, RtdeControl]:
        if self._recv is None or self._ctrl is None:
            raise HardwareError(f"UR5e at {self.config.host}: not connected (call connect() first)")
        return self._recv, self._ctrl

    def _lose_link(self, message: str) -> None:
        """A lost or frozen link: from now on no ur_rtde command is sent (ur_rtde 1.6.5 waits up to
        300 s, holding the GIL, for a non-real-time command such as ``speedStop`` to be done on a
        controller whose data stopped, and its disconnect blocks without a deadline); the
        controller's RTDE watchdog, armed with the first motion, stops the arm."""
        self.link_lost = True
        self._set_fault(message)

    def _set_fault(self, message: str) -> None:
        if not self._fault:
            self._fault = message
            log.error("UR5e fault: %s; stopping", message)
            self.stop()

    def _arm_backstop(self) -> None:
        """(Re-)arm the SIGALRM backstop (``config.loop_backstop_s``); only where SIGALRM has its
        default action (a program's own handler is left alone)."""
        after = self.config.loop_backstop_s
        if after <= 0 or not _ALARM_DEFAULT:
            return
        signal.setitimer(signal.ITIMER_REAL, after)
        self._backstop_armed = True

    def _disarm_backstop(self) -> None:
        if self._backstop_armed:
            signal.setitimer(signal.ITIMER_REAL, 0.0)
            self._backstop_armed = False

    def _note_link_lost(self, what: str) -> None:
        wd = self.config.watchdog_min_frequency
        after = (
            f"the controller's watchdog stops the arm {1e3 / wd:.0f} ms after the last input"
            if self._watchdog_armed or wd > 0
            else "no watchdog is armed"
        )
        self.cleanup_errors.append(f"{what} not sent: the link to the controller is lost; {after}")

    def _quiet(self, what: str, fn: Callable[[], object]) -> None:
        try:
            result = fn()
        except Exception as exc:  # noqa: BLE001 - stop paths must not raise
            self.cleanup_errors.append(f"{what}: {exc}")
            return
        if result is False:
            self.cleanup_errors.append(f"{what}: the controller returned False")


def _check_modes(recv: RtdeReceive, host: str) -> None:
    """Refuse a robot whose safety mode or robot mode does not allow motion."""
    safety = int(recv.getSafetyMode())
    if safety not in SAFETY_MODES_OK:
        raise HardwareError(
            f"UR5e at {host} is in safety mode {safety_mode_name(safety)}: clear it on the "
            "teach pendant, then retry"
        )
    mode = int(recv.getRobotMode())
    if mode != ROBOT_MODE_RUNNING:
        raise HardwareError(
            f"UR5e at {host} is in robot mode {robot_mode_name(mode)}: power on and release "
            "the brakes on the teach pendant"
        )


def _quietly(fn: Callable[[], object]) -> None:
    try:
        fn()
    except Exception as exc:  # noqa: BLE001 - cleanup of a half-built connection
        log.warning("UR5e cleanup step failed: %s", exc)


#: SIGALRM has its default action (terminate) here, so the loop backstop may use it
_ALARM_DEFAULT = hasattr(signal, "setitimer") and signal.getsignal(signal.SIGALRM) == signal.SIG_DFL

#: interfaces left behind on a lost link: kept alive (never destroyed) because ur_rtde's destructor
#: disconnects, and that blocks without a deadline on a controller that stopped answering
_ABANDONED: list[object] = []


def _abandon(*interfaces: object) -> None:
    """Keep ``interfaces`` referenced for the life of the process, out of the garbage collector's
    reach (a self-referencing list frozen by :func:`gc.freeze`), so that no destructor runs."""
    keep: list[object] = [i for i in interfaces if i is not None]
    keep.append(keep)
    _ABANDONED.append(keep)
    gc.freeze()


def _abandon_control(ctrl: RtdeControl) -> None:
    """A control interface that came back after its deadline: end its script, disconnect."""
    _quietly(lambda: ctrl.speedStop(2.0))
    _quietly(ctrl.stopScript)
    _quietly(ctrl.disconnect)
