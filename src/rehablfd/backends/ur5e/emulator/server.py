"""The emulator's TCP servers on loopback: RTDE (30004), dashboard (29999), script (30003),
and the 500 Hz period thread that ticks the :class:`EmulatedController` and streams the outputs.

Every thread stops itself: the accept loops and the connection handlers poll a stop event
(socket timeouts of :data:`POLL_S`), :meth:`Ur5eEmulator.stop` closes every socket and joins
every thread with a deadline, and the emulator stops by itself after ``idle_timeout_s`` without
any client connected (once a client has come and gone, or from the start).
"""

from __future__ import annotations

import ipaddress
import logging
import os
import socket
import struct
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Self

from rehablfd.backends.ur5e.emulator import wire
from rehablfd.backends.ur5e.emulator.controller import (
    RUNTIME_PLAYING,
    SAFETY_PROTECTIVE_STOP,
    EmulatedController,
    zero_of,
)
from rehablfd.errors import ParameterError

log = logging.getLogger(__name__)

RTDE_PORT = 30004
DASHBOARD_PORT = 29999
SCRIPT_PORT = 30003


def free_loopback_host() -> str:
    """A 127.0.0.x address whose three UR ports are free (x random, so that parallel runs differ)."""
    import os
    import random
    import time

    rng = random.Random(os.getpid() ^ time.monotonic_ns())
    for _ in range(50):
        host = f"127.0.0.{rng.randrange(20, 250)}"
        socks: list[socket.socket] = []
        try:
            for port in (RTDE_PORT, DASHBOARD_PORT, SCRIPT_PORT):
                s = socket.socket()
                socks.append(s)
                s.bind((host, port))
            return host
        except OSError:
            continue
        finally:
            for s in socks:
                s.close()
    raise RuntimeError("no free 127.0.0.x address for the emulator")


#: how often blocked threads look at the stop event [s]
POLL_S = 0.1
#: a client that does not take a data package within this long is dropped [s]
SEND_TIMEOUT_S = 0.5
#: controller version reported on RTDE ('v'); ur_rtde picks script lines by it
CONTROLLER_VERSION = (5, 11, 1, 108318)
POLYSCOPE_LINE = "URSoftware 5.11.1.108318 (Dec 06 2021)"
SERIAL_NUMBER = "20235500042"
DASHBOARD_WELCOME = "Connected: Universal Robots Dashboard Server"


def check_loopback(host: str) -> str:
    """``host`` if it is a loopback IPv4 address (127.0.0.0/8); the emulator serves nothing else."""
    try:
        addr = ipaddress.ip_address(host)
    except ValueError:
        raise ParameterError(
            f"--host {host!r}: the emulator binds a loopback IP address only (127.0.0.1 .. 127.255.255.254)"
        ) from None
    if addr.version != 4 or not addr.is_loopback:
        raise ParameterError(
            f"--host {host}: not a loopback address; the emulator never serves another network"
        )
    return host


@dataclass
class TimingStats:
    """The period thread's own timing (wall clock)."""

    periods: int = 0
    late_periods: int = 0  # started more than one period after their due time
    skipped_periods: int = 0  # dropped when more than MAX_CATCH_UP periods behind
    max_lateness_s: float = 0.0
    tick_compute_s: list[float] = field(default_factory=list)
    #: (kind, time.monotonic()) of each fault injected: the system-wide clock, so that a client
    #: process can time its detection from the injection itself
    faults_injected: list[tuple[str, float]] = field(default_factory=list)


#: periods the thread catches up back to back (each a physics period, shorter than the 2 ms
#: period) before it skips
MAX_CATCH_UP = 50


class _RtdeConn:
    def __init__(self, sock: socket.socket, cid: int) -> None:
        self.sock = sock
        self.cid = cid
        self.output: wire.Recipe | None = None
        self.every = 1
        self.inputs: dict[int, wire.Recipe] = {}
        self.started = False
        self.send_lock = threading.Lock()
        self.closed = False

    def send(self, data: bytes) -> None:
        with self.send_lock:
            self.sock.sendall(data)


class Ur5eEmulator:
    """The servers around one :class:`EmulatedController`; a context manager.

    Parameters
    ----------
    controller
        the emulated controller (owns the MuJoCo UR5e).
    host
        loopback address to bind (other 127.x addresses let emulators run side by side).
    idle_timeout_s
        stop after this long with no client connected [s]; ``None`` never.
    ports
        (RTDE, dashboard, script) ports; UR's fixed ones by default (ur_rtde 1.6.5
        cannot be told other ports for RTDE).
    fault_schedule
        ``(kind, value, seconds after the first speedL)`` faults to inject.
    realtime_priority
        > 0: run the period thread under SCHED_FIFO at this priority
        (Linux; needs CAP_SYS_NICE), as a UR controller's real-time loop; 0: normal scheduling.
    """

    def __init__(
        self,
        controller: EmulatedController,
        host: str = "127.0.0.1",
        idle_timeout_s: float | None = 60.0,
        ports: tuple[int, int, int] = (RTDE_PORT, DASHBOARD_PORT, SCRIPT_PORT),
        fault_schedule: list[tuple[str, float | None, float]] | None = None,
        realtime_priority: int = 0,
    ) -> None:
        self.controller = controller
        self.host = check_loopback(host)
        self.idle_timeout_s = idle_timeout_s
        self.ports = ports
        self.fault_schedule = sorted(fault_schedule or [], key=lambda f: f[2])
        self.timing = TimingStats()
        self._stop = threading.Event()
        self._stopped = threading.Event()
        self._threads: list[threading.Thread] = []
        self._listeners: list[socket.socket] = []
        self._conns_lock = threading.Lock()
        self._rtde: list[_RtdeConn] = []
        self._others: list[socket.socket] = []
        self._cid = 0
        self._last_client_time = time.monotonic()
        self._input_owner: dict[str, int] = {}
        self.realtime_priority = int(realtime_priority)
        self.realtime_error = ""
        self.stop_reason = ""
        self.on_stop: Callable[[str], None] | None = None

    # -- lifecycle ---------------------------------------------------------------------------
    def start(self) -> Ur5eEmulator:
        """Bind the three ports and start the threads.

        Raises
        ------
        ParameterError
            a port is taken (another emulator or controller on this address).
        """
        handlers = (self._serve_rtde, self._serve_dashboard, self._serve_script)
        try:
            for port in self.ports:
                s = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
                s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
                self._listeners.append(s)
                s.bind((self.host, port))
                s.listen(8)
                s.settimeout(POLL_S)
        except OSError as exc:
            self._close_listeners()
            raise ParameterError(
                f"emulator: cannot listen on {self.host}:{port}: {exc.strerror or exc} "
                "(another emulator on this address? pick another 127.x address)"
            ) from None
        for listener, handler in zip(self._listeners, handlers, strict=True):
            self._spawn(
                self._accept_loop, listener, handler, name=f"accept-{listener.getsockname()[1]}"
            )
        self._spawn(self._period_loop, name="period")
        log.info("UR5e emulator on %s (RTDE %d, dashboard %d, script %d)", self.host, *self.ports)
        return self

    def __enter__(self) -> Self:
        self.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop("context exit")

    def stop(self, reason: str = "stopped", join_s: float = 3.0) -> None:
        """Close every socket and join every thread (each within ``join_s``). Idempotent."""
        if not self.stop_reason:
            self.stop_reason = reason
        self._stop.set()
        self._close_listeners()
        self._close_connections()
        me = threading.current_thread()
        deadline = time.monotonic() + join_s
        for t in list(self._threads):
            if t is not me:
                t.join(max(0.0, deadline - time.monotonic()))
        self._stopped.set()

    def wait(self, timeout: float | None = None) -> bool:
        """Block until the emulator stopped (idle timeout, :meth:`stop`); True if it did."""
        end = None if timeout is None else time.monotonic() + timeout
        while not self._stop.is_set():
            if end is not None and time.monotonic() >= end:
                return False
            self._stop.wait(POLL_S)
        return True

    @property
    def running(self) -> bool:
        return not self._stop.is_set()

    def alive_threads(self) -> list[str]:
        return [t.name for t in self._threads if t.is_alive()]

    def client_count(self) -> int:
        with self._conns_lock:
            return len(self._rtde) + len(self._others)

    # -- helpers -----------------------------------------------------------------------------
    def _spawn(self, fn: Callable[..., None], *args: object, name: str) -> None:
        t = threading.Thread(target=fn, args=args, name=f"ur5e-emulator {name}", daemon=True)
        self._threads.append(t)
        self._threads = [x for x in self._threads if x.is_alive() or x is t]
        t.start()

    def _close_listeners(self) -> None:
        for s in self._listeners:
            try:
                s.close()
            except OSError:
                pass

    def _close_connections(self) -> None:
        with self._conns_lock:
            socks = [c.sock for c in self._rtde] + list(self._others)
            for c in self._rtde:
                c.closed = True
                c.started = False
            self._input_owner.clear()  # the server closed them: their registers are free at once
        for s in socks:
            try:
                s.shutdown(socket.SHUT_RDWR)
            except OSError:
                pass
            try:
                s.close()
            except OSError:
                pass

    def _accept_loop(
        self, listener: socket.socket, handler: Callable[[socket.socket], None]
    ) -> None:
        while not self._stop.is_set():
            try:
                sock, _ = listener.accept()
            except TimeoutError:
                continue
            except OSError:
                return
            sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            sock.settimeout(POLL_S)
            self._last_client_time = time.monotonic()
            self._spawn(handler, sock, name=f"conn-{listener.getsockname()[1]}")

    def _recv_some(self, sock: socket.socket) -> bytes | None:
        """Bytes from ``sock``; b"" on timeout, None when closed or stopping."""
        if self._stop.is_set():
            return None
        try:
            data = sock.recv(65536)
        except TimeoutError:
            return b""
        except OSError:
            return None
        return data if data else None

    # -- RTDE --------------------------------------------------------------------------------
    def _serve_rtde(self, sock: socket.socket) -> None:
        with self._conns_lock:
            self._cid += 1
            conn = _RtdeConn(sock, self._cid)
            self._rtde.append(conn)
        buf = bytearray()
        try:
            while True:
                data = self._recv_some(sock)
                if data is None:
                    return
                buf += data
                for msg_type, payload in wire.split_messages(buf):
                    self._rtde_message(conn, msg_type, payload)
        except (wire.WireError, OSError) as exc:
            log.warning("RTDE connection %d closed: %s", conn.cid, exc)
        finally:
            with self._conns_lock:
                conn.closed = True
                if conn in self._rtde:
                    self._rtde.remove(conn)
                for name, owner in list(self._input_owner.items()):
                    if owner == conn.cid:
                        del self._input_owner[name]
            self._last_client_time = time.monotonic()
            try:
                sock.close()
            except OSError:
                pass

    def _rtde_message(self, conn: _RtdeConn, msg_type: int, payload: bytes) -> None:
        ctrl = self.controller
        if msg_type == wire.DATA_PACKAGE:
            if not payload:
                raise wire.WireError("empty data package")
            recipe = conn.inputs.get(payload[0])
            if recipe is None or not recipe.valid:
                ctrl.stats.bad_packages += 1
                return
            try:
                values = wire.unpack_data(recipe, payload[1:])
            except wire.WireError as exc:
                ctrl.stats.bad_packages += 1
                log.warning("%s: ignored", exc)
                return
            ctrl.write_inputs(values)  # type: ignore[arg-type]
            return
        if ctrl.faults.silent:
            return  # a silent controller answers nothing
        if msg_type == wire.REQUEST_PROTOCOL_VERSION:
            version = struct.unpack(">H", payload[:2])[0] if len(payload) >= 2 else 0
            conn.send(wire.frame(msg_type, bytes([1 if version in (1, 2) else 0])))
        elif msg_type == wire.GET_URCONTROL_VERSION:
            conn.send(wire.frame(msg_type, struct.pack(">IIII", *CONTROLLER_VERSION)))
        elif msg_type == wire.SETUP_OUTPUTS:
            if len(payload) < 8:
                raise wire.WireError("output setup without a frequency")
            freq = struct.unpack(">d", payload[:8])[0]
            recipe = wire.output_recipe(1, wire.names_of(payload[8:]))
            if not (0 < freq <= 500):
                recipe = wire.Recipe(0, recipe.names, recipe.types)  # id 0: refused
            conn.output = recipe
            conn.every = max(1, round(500.0 / freq)) if 0 < freq <= 500 else 1
            conn.send(wire.frame(msg_type, recipe.setup_reply()))
        elif msg_type == wire.SETUP_INPUTS:
            names = wire.names_of(payload)
            with self._conns_lock:
                taken = {n for n, owner in self._input_owner.items() if owner != conn.cid}
                recipe = wire.input_recipe(len(conn.inputs) + 1, names, taken)
                if recipe.valid:
                    for n in names:
                        self._input_owner[n] = conn.cid
                    conn.inputs[recipe.recipe_id] = recipe
                else:
                    recipe = wire.Recipe(0, recipe.names, recipe.types)
            conn.send(wire.frame(msg_type, recipe.setup_reply()))
        elif msg_type == wire.START:
            ok = conn.output is not None and conn.output.valid and conn.output.recipe_id != 0
            conn.started = ok
            conn.send(wire.frame(msg_type, bytes([1 if ok else 0])))
        elif msg_type == wire.PAUSE:
            conn.started = False
            conn.send(wire.frame(msg_type, b"\x01"))
        else:
            log.warning("RTDE connection %d: unknown message type %d ignored", conn.cid, msg_type)

    # -- the period thread -------------------------------------------------------------------
    def _set_realtime(self) -> None:
        if self.realtime_priority <= 0:
            return
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(self.realtime_priority))
        except (AttributeError, OSError) as exc:
            self.realtime_error = (
                f"SCHED_FIFO {self.realtime_priority} refused ({exc}); normal scheduling"
            )
            log.warning("emulator period thread: %s", self.realtime_error)

    def _period_loop(self) -> None:
        self._set_realtime()
        ctrl = self.controller
        period = ctrl.period
        due = time.perf_counter()
        sent_messages = 0
        try:
            while not self._stop.is_set():
                now = time.perf_counter()
                if now < due:
                    time.sleep(due - now)
                    continue
                lateness = now - due
                if lateness > period:
                    self.timing.late_periods += 1
                self.timing.max_lateness_s = max(self.timing.max_lateness_s, lateness)
                if lateness > MAX_CATCH_UP * period:
                    # too far behind to catch up: the arm freezes for those periods, the clock
                    # does not (a controller's timestamp follows real time)
                    skipped = int(lateness / period)
                    self.timing.skipped_periods += skipped
                    ctrl.skip_periods(skipped)
                    due += skipped * period
                t0 = time.perf_counter()
                ctrl.tick()
                self._scheduled_faults()
                if ctrl.faults.drop_requested:
                    ctrl.faults.drop_requested = False
                    log.warning("fault: dropping every connection")
                    self._close_connections()
                self._stream(ctrl, sent_messages)
                sent_messages = len(ctrl.messages)
                self.timing.periods += 1
                if len(self.timing.tick_compute_s) < 200_000:
                    self.timing.tick_compute_s.append(time.perf_counter() - t0)
                due += period
                self._check_idle()
        except Exception as exc:
            log.exception("emulator period loop failed")
            self.stop(f"period loop failed: {exc}")

    def _scheduled_faults(self) -> None:
        ctrl = self.controller
        first = ctrl.stats.first_speedl_tick
        while self.fault_schedule and first >= 0:
            kind, value, after_s = self.fault_schedule[0]
            if (ctrl.stats.ticks - first) * ctrl.period < after_s:
                return
            self.fault_schedule.pop(0)
            ctrl.inject(kind, value)
            self.timing.faults_injected.append((kind, time.monotonic()))

    def _stream(self, ctrl: EmulatedController, sent_messages: int) -> None:
        with self._conns_lock:
            conns = [c for c in self._rtde if c.started and not c.closed]
        if not conns or not ctrl.sends_data():
            return
        snap = ctrl.snapshot()
        new_messages = ctrl.messages[sent_messages:] if sent_messages <= len(ctrl.messages) else []
        for c in conns:
            if ctrl.stats.ticks % c.every:
                continue
            recipe = c.output
            assert recipe is not None
            values = {
                n: snap.get(n, zero_of(t)) for n, t in zip(recipe.names, recipe.types, strict=True)
            }
            data = wire.pack_data(recipe, values)  # type: ignore[arg-type]
            for m in new_messages:
                data = wire.text_message(m) + data
            try:
                with c.send_lock:
                    c.sock.settimeout(SEND_TIMEOUT_S)
                    c.sock.sendall(data)
                    c.sock.settimeout(POLL_S)
            except OSError as exc:
                log.warning("RTDE connection %d: dropped (%s)", c.cid, exc)
                c.closed = True
                try:
                    c.sock.close()
                except OSError:
                    pass

    def _check_idle(self) -> None:
        if self.idle_timeout_s is None:
            return
        if self.client_count() > 0:
            self._last_client_time = time.monotonic()
            return
        idle = time.monotonic() - self._last_client_time
        if idle > self.idle_timeout_s:
            log.info("no client for %.0f s: stopping", idle)
            self._stop.set()
            self.stop_reason = (
                self.stop_reason or f"idle for {self.idle_timeout_s:g} s without a client"
            )
            self._close_listeners()

    # -- dashboard ---------------------------------------------------------------------------
    def _serve_dashboard(self, sock: socket.socket) -> None:
        with self._conns_lock:
            self._others.append(sock)
        try:
            sock.sendall((DASHBOARD_WELCOME + "\n").encode())
            buf = b""
            while True:
                data = self._recv_some(sock)
                if data is None:
                    return
                buf += data
                while b"\n" in buf:
                    line, buf = buf.split(b"\n", 1)
                    cmd = line.decode("utf-8", "replace").strip()
                    if not cmd:
                        continue
                    answer = self._dashboard_answer(cmd)
                    if self.controller.faults.silent:
                        continue
                    sock.sendall((answer + "\n").encode())
                    if cmd == "quit":
                        return
        except OSError:
            return
        finally:
            self._release(sock)

    def _release(self, sock: socket.socket) -> None:
        """A dashboard or script connection's end: forgotten, the idle clock restarted, closed."""
        with self._conns_lock:
            if sock in self._others:
                self._others.remove(sock)
        self._last_client_time = time.monotonic()
        try:
            sock.close()
        except OSError:
            pass

    def _dashboard_answer(self, cmd: str) -> str:
        ctrl = self.controller
        low = cmd.lower()
        if cmd == "PolyscopeVersion":
            return POLYSCOPE_LINE
        if low == "get serial number":
            return SERIAL_NUMBER
        if low == "is in remote control":
            return "true"
        if low == "robotmode":
            return "Robotmode: RUNNING"
        if low in ("safetystatus", "safetymode"):
            name = "PROTECTIVE_STOP" if ctrl.safety_mode == SAFETY_PROTECTIVE_STOP else "NORMAL"
            return f"{'Safetystatus' if low == 'safetystatus' else 'Safetymode'}: {name}"
        if low == "programstate":
            playing = ctrl.runtime_state == RUNTIME_PLAYING
            return "PLAYING rtde_control" if playing else "STOPPED <unnamed>"
        if low == "running":
            return f"Program running: {str(ctrl.runtime_state == RUNTIME_PLAYING).lower()}"
        if low == "stop":
            return "Stopped" if ctrl.stop_program("dashboard stop") else "Failed to execute: stop"
        if low == "unlock protective stop":
            return ctrl.unlock_protective_stop()
        if low == "close safety popup":
            return "closing safety popup"
        if low == "close popup":
            return "closing popup"
        if low == "power on":
            return "Powering on"
        if low == "brake release":
            return "Brake releasing"
        if low == "quit":
            return "Disconnected"
        return f"could not understand: '{cmd}'"

    # -- script port -------------------------------------------------------------------------
    def _serve_script(self, sock: socket.socket) -> None:
        with self._conns_lock:
            self._others.append(sock)
        buf = b""
        try:
            while True:
                data = self._recv_some(sock)
                if data is None:
                    return
                buf += data
                program, buf = _complete_program(buf)
                if program is not None:
                    io, fo = wire.script_register_offsets(program)
                    log.info(
                        "program of %d bytes received (register offsets %d/%d)",
                        len(program),
                        io,
                        fo,
                    )
                    self.last_program = program
                    self.controller.load_program(io, fo)
        finally:
            self._release(sock)

    last_program: bytes = b""


def _complete_program(buf: bytes) -> tuple[bytes | None, bytes]:
    """A complete ``def name(): ... end`` program at the start of ``buf`` (the rest is kept);
    bytes before a ``def`` line are discarded (single script lines are not emulated)."""
    start = buf.find(b"def ")
    if start < 0:
        return None, buf[-8:] if len(buf) > 8 else buf
    if start > 0 and buf[start - 1 : start] != b"\n":
        return None, buf
    pos = start
    while True:
        nl = buf.find(b"\n", pos)
        if nl < 0:
            return None, buf[start:]
        line = buf[pos:nl].rstrip(b"\r")
        if line == b"end" and pos > start:
            return buf[start : nl + 1], buf[nl + 1 :]
        pos = nl + 1
