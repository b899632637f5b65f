"""Reaching the UR controller with a deadline, so that a user never waits on a stalled robot.

The problem (ur_rtde's constructors; the figures in docs/robot.md, "Connecting with a
deadline"):

* when nothing listens on the robot's port, ``RTDEReceiveInterface(host)`` raises at once
  (``RuntimeError: Could not connect to: HOST at 30004``);
* when the port **accepts** the connection and never answers (a half-booted controller, a
  firewall that proxies, the wrong device at that address), the constructor blocks for over a
  minute — and it blocks **holding the GIL**: a Python thread that waits for it with
  ``join(timeout)`` does not get to run while the constructor is blocked.

So a daemon thread with a deadline alone cannot bound the wait, and a stuck constructor cannot be
killed. The choice made here, in three layers:

1. **Probe first, in pure Python, with socket timeouts** (:func:`probe_controller`): open each
   port the constructors will open and check that something *answers* — the RTDE protocol
   handshake on 30004 (the very first bytes ur_rtde sends, ``00 05 56 00 02``: request protocol
   version 2), the dashboard's welcome line on 29999, a TCP connect on the script port 30003.
   The probe has no side effects on the robot. This catches the unreachable and the silent host
   within ``connect_timeout_s`` with a message that names host, port and what timed out.
2. **Construct in a daemon worker thread, joined with a deadline** (:func:`call_with_deadline`):
   bounds any constructor that releases the GIL (the test stand-ins, other builds).
3. **A hard backstop** for the remaining race (the robot stops answering between the probe and
   the constructor): :func:`faulthandler.dump_traceback_later` runs in a C thread that needs no
   GIL; after ``timeout + backstop`` it prints the stack and ends the process with status 1.
   Nothing moves at that point (no motion command has been sent), so ending the process is safe.

A subprocess probe that runs ur_rtde's own constructor would test the same ports but costs an
interpreter start and, for the control interface, uploads and starts a script on the robot;
the socket probe does neither.
"""

from __future__ import annotations

import faulthandler
import logging
import socket
import sys
import threading
import time
from collections.abc import Callable
from typing import TypeVar, cast

from rehablfd.backends.ur5e.config import DASHBOARD_PORT, RTDE_PORT, SCRIPT_PORT
from rehablfd.errors import HardwareError

T = TypeVar("T")
log = logging.getLogger(__name__)

#: The first message ur_rtde sends on 30004: size 5 (uint16 BE), type 'V' (86,
#: RTDE_REQUEST_PROTOCOL_VERSION), protocol version 2 (uint16 BE).
RTDE_PROTOCOL_REQUEST = b"\x00\x05V\x00\x02"
RTDE_TYPE_PROTOCOL_VERSION = ord("V")


def _connect(host: str, port: int, deadline: float, what: str) -> socket.socket:
    remaining = deadline - time.monotonic()
    if remaining <= 0:
        raise HardwareError(f"UR controller at {host}:{port}: no time left to connect ({what})")
    try:
        return socket.create_connection((host, port), timeout=remaining)
    except ConnectionRefusedError as exc:
        raise HardwareError(
            f"cannot reach the UR controller at {host}:{port} (connection refused): "
            "check the IP address, that the robot is booted and that it is in remote control"
        ) from exc
    except TimeoutError as exc:
        raise HardwareError(
            f"cannot reach the UR controller at {host}:{port}: no answer to the TCP connection "
            f"within {remaining:.1f} s (wrong address, cable, or network)"
        ) from exc
    except OSError as exc:
        raise HardwareError(
            f"cannot reach the UR controller at {host}:{port}: {exc.strerror or exc}"
        ) from exc


def _recv_exactly(sock: socket.socket, n: int, deadline: float) -> bytes:
    data = b""
    while len(data) < n:
        remaining = deadline - time.monotonic()
        if remaining <= 0:
            raise TimeoutError
        sock.settimeout(remaining)
        chunk = sock.recv(n - len(data))
        if not chunk:
            raise ConnectionError("closed by the peer")
        data += chunk
    return data


def probe_rtde(host: str, deadline: float, port: int = RTDE_PORT) -> None:
    """Check that an RTDE server answers on ``host:port`` before ``deadline``.

    Sends ``RTDE_REQUEST_PROTOCOL_VERSION`` (v2) and waits for a reply of the same type; the
    ``accepted`` byte is not checked (ur_rtde itself falls back to v1 on old controllers).

    Parameters
    ----------
    host
        the controller's address.
    deadline
        :func:`time.monotonic` time [s] by which the probe must have finished.
    port
        the RTDE port (30004 on every UR controller).

    Raises
    ------
    HardwareError
        refused, timed out, closed, or not an RTDE server; the message names
        host, port and the step that failed.
    """
    sock = _connect(host, port, deadline, "RTDE")
    try:
        sock.sendall(RTDE_PROTOCOL_REQUEST)
        header = _recv_exactly(sock, 3, deadline)
    except TimeoutError as exc:
        raise HardwareError(
            f"the UR controller at {host}:{port} accepted the connection but did not answer the "
            "RTDE handshake in time: is this a UR controller, fully booted? (ur_rtde would block "
            "for over a minute here)"
        ) from exc
    except OSError as exc:
        raise HardwareError(f"RTDE handshake with {host}:{port} failed: {exc}") from exc
    finally:
        sock.close()
    if header[2] != RTDE_TYPE_PROTOCOL_VERSION:
        raise HardwareError(
            f"{host}:{port} answered, but not as an RTDE server (reply type {header[2]}, expected "
            f"{RTDE_TYPE_PROTOCOL_VERSION})"
        )


def probe_dashboard(host: str, deadline: float, port: int = DASHBOARD_PORT) -> None:
    """Check that the dashboard server on ``host:port`` sends its welcome line before ``deadline``."""
    sock = _connect(host, port, deadline, "dashboard")
    try:
        data = b""
        while b"\n" not in data:
            data += _recv_exactly(sock, 1, deadline)
    except TimeoutError as exc:
        raise HardwareError(
            f"the UR dashboard server at {host}:{port} accepted the connection but sent no "
            "welcome line in time"
        ) from exc
    except OSError as exc:
        raise HardwareError(f"UR dashboard server at {host}:{port}: {exc}") from exc
    finally:
        sock.close()


def probe_port(host: str, deadline: float, port: int = SCRIPT_PORT) -> None:
    """Check that ``host:port`` accepts a TCP connection before ``deadline`` (the script port,
    to which ur_rtde only writes)."""
    _connect(host, port, deadline, "script").close()


def probe_controller(host: str, timeout_s: float, control: bool = True) -> None:
    """Run the probes ur_rtde's constructors need, all within ``timeout_s`` [s].

    Parameters
    ----------
    host
        the controller's address.
    timeout_s
        total deadline [s] for all probes.
    control
        also probe the dashboard (29999) and script (30003) ports that
        ``RTDEControlInterface`` opens; ``False`` probes RTDE (30004) only.

    Raises
    ------
    HardwareError
        the first probe that failed, naming host, port and what timed out.
    """
    deadline = time.monotonic() + timeout_s
    probe_rtde(host, deadline)
    if control:
        probe_dashboard(host, deadline)
        probe_port(host, deadline)


def _arm_backstop(after_s: float, what: str) -> bool:
    """Arm the faulthandler exit after ``after_s`` [s] on the process's real stderr; False (and a
    warning) when no stream with a file descriptor is available (e.g. a GUI without a console)."""
    for stream in (sys.stderr, sys.__stderr__):
        try:
            if stream is None:
                continue
            stream.fileno()
        except (AttributeError, OSError, ValueError):
            continue
        faulthandler.dump_traceback_later(after_s, repeat=False, file=stream, exit=True)
        return True
    log.warning("no stderr file descriptor: the hard backstop for %s is not armed", what)
    return False


def call_with_deadline(
    fn: Callable[[], T],
    what: str,
    timeout_s: float,
    backstop_s: float = 0.0,
    on_late_result: Callable[[T], None] | None = None,
) -> T:
    """Call ``fn()`` in a daemon worker thread and wait at most ``timeout_s`` [s] for it.

    Parameters
    ----------
    fn
        the blocking call (an RTDE interface constructor).
    what
        what is being called, for the error message (``"RTDEControlInterface(10.0.0.2)"``).
    timeout_s
        deadline [s].
    backstop_s
        if > 0, arm :func:`faulthandler.dump_traceback_later` for
        ``timeout_s + backstop_s``: should ``fn`` block while holding the GIL (so that this
        function cannot return), the process prints its stacks and exits with status 1.
        This replaces any timer armed earlier with ``dump_traceback_later``.
    on_late_result
        called with the result if ``fn`` returns after the deadline was
        reported or after the wait was interrupted (Ctrl-C), e.g. to disconnect an interface
        that nobody will use.

    Returns
    -------
    object
        What ``fn`` returned.

    Raises
    ------
    HardwareError
        ``fn`` did not return in time (the worker thread is abandoned; it is a
        daemon thread and does not keep the process alive), or ``fn`` raised (chained).
    """
    outcome: dict[str, object] = {}
    abandoned = threading.Event()
    lock = threading.Lock()

    def worker() -> None:
        try:
            result = fn()
        except BaseException as exc:  # noqa: BLE001 - handed to the caller
            outcome["error"] = exc
            return
        with lock:
            outcome["result"] = result
            late = abandoned.is_set()
        if late and on_late_result is not None:
            try:
                on_late_result(result)
            except Exception as exc:  # noqa: BLE001 - nobody is left to tell but the log
                log.warning("cleaning up %s after its deadline failed: %s", what, exc)

    thread = threading.Thread(target=worker, name=f"rehablfd-connect {what}", daemon=True)
    armed = backstop_s > 0 and _arm_backstop(timeout_s + backstop_s, what)
    try:
        thread.start()
        thread.join(timeout_s)
    except BaseException:  # Ctrl-C while waiting: whatever comes back must be cleaned up
        with lock:
            abandoned.set()
            done = "result" in outcome
        if done and on_late_result is not None:
            on_late_result(cast(T, outcome["result"]))
        raise
    finally:
        if armed:
            faulthandler.cancel_dump_traceback_later()
    with lock:
        if "result" not in outcome and "error" not in outcome:
            abandoned.set()
            raise HardwareError(
                f"{what} did not return within {timeout_s:g} s: the robot accepted the "
                "connection but stopped answering; check the controller and the network, then retry"
            )
    if "error" in outcome:
        exc = cast(BaseException, outcome["error"])
        if isinstance(exc, HardwareError):
            raise exc
        if not isinstance(exc, Exception):
            raise exc
        raise HardwareError(f"{what} failed: {exc}") from exc
    return cast(T, outcome["result"])
