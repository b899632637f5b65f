"""Connecting with a deadline, on loopback sockets this test controls (no network needed).

Each test binds its own random 127.x.y.z address (all of 127/8 is loopback on Linux), so the
fixed UR ports (30004, 29999, 30003) never collide with a parallel run. The tests marked
``robot`` run the real ur_rtde 1.6.5 constructors against those sockets.
"""

from __future__ import annotations

import os
import random
import signal
import socket
import subprocess
import sys
import textwrap
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

from rehablfd.backends.ur5e.config import DASHBOARD_PORT, RTDE_PORT, SCRIPT_PORT, UrConfig
from rehablfd.backends.ur5e.connect import (
    RTDE_PROTOCOL_REQUEST,
    call_with_deadline,
    probe_controller,
    probe_rtde,
)
from rehablfd.errors import HardwareError

#: the issue's bound: an unreachable or silent host fails within this [s]
USER_WAIT_LIMIT_S = 5.0
PROBE_TIMEOUT_S = 1.0


class LoopbackRobot:
    """Listening sockets on one loopback address; per port: "silent", "rtde", "dashboard",
    "accept" (accepts, sends nothing, like ur_rtde's script port) or "garbage"."""

    def __init__(self, behaviours: dict[int, str]) -> None:
        self.host = ""
        self._servers: list[socket.socket] = []
        self._conns: list[socket.socket] = []
        self._stop = threading.Event()
        for _ in range(20):
            host = f"127.{random.randint(1, 254)}.{random.randint(0, 254)}.{random.randint(1, 254)}"
            try:
                servers = [self._listen(host, port) for port in behaviours]
            except OSError:
                for s in self._servers:
                    s.close()
                self._servers = []
                continue
            self.host = host
            break
        else:  # pragma: no cover
            pytest.skip("no free loopback address for the UR ports")
        for server, behaviour in zip(servers, behaviours.values()):
            threading.Thread(target=self._serve, args=(server, behaviour), daemon=True).start()

    def _listen(self, host: str, port: int) -> socket.socket:
        s = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        self._servers.append(s)
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        s.bind((host, port))
        s.listen(8)
        s.settimeout(0.1)
        return s

    def _serve(self, server: socket.socket, behaviour: str) -> None:
        while not self._stop.is_set():
            try:
                conn, _ = server.accept()
            except TimeoutError:
                continue
            except OSError:
                return
            self._conns.append(conn)
            if behaviour == "rtde":
                threading.Thread(target=self._answer_rtde, args=(conn,), daemon=True).start()
            elif behaviour == "dashboard":
                conn.sendall(b"Connected: Universal Robots Dashboard Server\n")
            elif behaviour == "garbage":
                conn.sendall(b"HTTP/1.1 400\r\n")

    @staticmethod
    def _answer_rtde(conn: socket.socket) -> None:
        try:
            conn.settimeout(2.0)
            if conn.recv(5) == RTDE_PROTOCOL_REQUEST:
                conn.sendall(b"\x00\x04V\x01")  # size 4, type 'V', accepted
        except OSError:
            pass

    def close(self) -> None:
        self._stop.set()
        for s in self._servers + self._conns:
            try:
                s.close()
            except OSError:
                pass


@pytest.fixture
def robot_at() -> Iterator[callable]:
    made: list[LoopbackRobot] = []

    def factory(behaviours: dict[int, str]) -> LoopbackRobot:
        r = LoopbackRobot(behaviours)
        made.append(r)
        return r

    yield factory
    for r in made:
        r.close()


def closed_host() -> str:
    """A loopback address where nothing listens on the UR ports."""
    return f"127.{random.randint(1, 254)}.{random.randint(0, 254)}.{random.randint(1, 254)}"


# -- the probes ------------------------------------------------------------------------------


def test_unreachable_host_is_a_clear_error_at_once():
    host = closed_host()
    t0 = time.monotonic()
    with pytest.raises(HardwareError, match=rf"{host}:30004 \(connection refused\)"):
        probe_controller(host, PROBE_TIMEOUT_S)
    assert time.monotonic() - t0 < USER_WAIT_LIMIT_S


def test_a_port_that_accepts_and_never_answers_is_a_deadline_error(robot_at):
    robot = robot_at({RTDE_PORT: "silent"})
    t0 = time.monotonic()
    with pytest.raises(
        HardwareError, match=rf"{robot.host}:30004 accepted the connection but did not answer"
    ):
        probe_controller(robot.host, PROBE_TIMEOUT_S)
    waited = time.monotonic() - t0
    assert PROBE_TIMEOUT_S * 0.8 <= waited < USER_WAIT_LIMIT_S


def test_a_silent_dashboard_is_named(robot_at):
    robot = robot_at({RTDE_PORT: "rtde", DASHBOARD_PORT: "silent", SCRIPT_PORT: "accept"})
    with pytest.raises(HardwareError, match=r"dashboard server at .*:29999 .* no welcome line"):
        probe_controller(robot.host, PROBE_TIMEOUT_S)


def test_a_missing_script_port_is_named(robot_at):
    robot = robot_at({RTDE_PORT: "rtde", DASHBOARD_PORT: "dashboard"})
    with pytest.raises(HardwareError, match=r":30003 \(connection refused\)"):
        probe_controller(robot.host, PROBE_TIMEOUT_S)


def test_something_that_is_not_rtde_is_named(robot_at):
    robot = robot_at({RTDE_PORT: "garbage"})
    with pytest.raises(HardwareError, match="not as an RTDE server"):
        probe_rtde(robot.host, time.monotonic() + PROBE_TIMEOUT_S)


def test_a_controller_that_answers_passes(robot_at):
    robot = robot_at({RTDE_PORT: "rtde", DASHBOARD_PORT: "dashboard", SCRIPT_PORT: "accept"})
    probe_controller(robot.host, PROBE_TIMEOUT_S)  # no error


# -- call_with_deadline ----------------------------------------------------------------------


def test_call_with_deadline_returns_wraps_and_times_out():
    assert call_with_deadline(lambda: 42, "answer", 1.0) == 42
    with pytest.raises(HardwareError, match=r"thing failed: boom") as info:
        call_with_deadline(lambda: (_ for _ in ()).throw(RuntimeError("boom")), "thing", 1.0)
    assert isinstance(info.value.__cause__, RuntimeError)
    release = threading.Event()
    t0 = time.monotonic()
    try:
        with pytest.raises(HardwareError, match=r"slow\(\) did not return within 0\.3 s"):
            call_with_deadline(lambda: release.wait(10), "slow()", 0.3, backstop_s=5.0)
        assert time.monotonic() - t0 < 1.5
    finally:
        release.set()


def test_ctrl_c_while_waiting_cleans_up_what_comes_back_later():
    release, cleaned = threading.Event(), threading.Event()
    # a real SIGINT, as Ctrl-C sends: it wakes the main thread from its join (interrupt_main only
    # schedules the handler for the next bytecode, which a loaded machine may run after the join)
    timer = threading.Timer(0.2, lambda: os.kill(os.getpid(), signal.SIGINT))
    timer.start()
    try:
        with pytest.raises(KeyboardInterrupt):
            call_with_deadline(
                lambda: release.wait(5) and "iface",
                "ctor",
                3.0,
                on_late_result=lambda r: cleaned.set(),
            )
    finally:
        release.set()
        timer.cancel()
    assert cleaned.wait(2.0), "the interface that came back after Ctrl-C was not cleaned up"


# -- the real ur_rtde 1.6.5 --------------------------------------------------------------------


@pytest.mark.robot
def test_real_ur_rtde_on_an_unreachable_host_fails_within_5_s():
    pytest.importorskip("rtde_control")
    from rehablfd.backends.ur5e.rtde import UrRtdeBackend

    host = closed_host()
    t0 = time.monotonic()
    with pytest.raises(HardwareError, match=host):
        UrRtdeBackend(UrConfig(host=host, connect_timeout_s=2.0)).connect()
    assert time.monotonic() - t0 < USER_WAIT_LIMIT_S


@pytest.mark.robot
def test_real_ur_rtde_without_the_probe_reports_refusal_too():
    pytest.importorskip("rtde_control")
    from rehablfd.backends.ur5e.rtde import UrRtdeBackend

    host = closed_host()
    with pytest.raises(HardwareError, match=r"RTDEReceiveInterface.*failed: .*Could not connect"):
        UrRtdeBackend(UrConfig(host=host), probe=False).connect()


@pytest.mark.robot
def test_real_ur_rtde_on_a_silent_host_fails_within_5_s(robot_at):
    """ur_rtde's own constructor would block > 65 s here (holding the GIL); the probe stops it."""
    pytest.importorskip("rtde_control")
    from rehablfd.backends.ur5e.rtde import UrRtdeBackend

    robot = robot_at({RTDE_PORT: "silent", DASHBOARD_PORT: "silent", SCRIPT_PORT: "silent"})
    t0 = time.monotonic()
    with pytest.raises(HardwareError, match="did not answer the RTDE handshake"):
        UrRtdeBackend(UrConfig(host=robot.host, connect_timeout_s=2.0)).connect()
    assert time.monotonic() - t0 < USER_WAIT_LIMIT_S


@pytest.mark.robot
def test_the_backstop_ends_a_process_stuck_in_ur_rtde(robot_at):
    """Without the probe, ur_rtde blocks holding the GIL; the faulthandler backstop still ends
    the process (status 1) after construct_timeout_s + connect_backstop_s."""
    pytest.importorskip("rtde_control")
    robot = robot_at({RTDE_PORT: "silent"})
    src = Path(__file__).resolve().parents[2] / "src"
    code = textwrap.dedent(
        f"""
        from rehablfd.backends.ur5e.config import UrConfig
        from rehablfd.backends.ur5e.rtde import UrRtdeBackend
        cfg = UrConfig(host={robot.host!r}, construct_timeout_s=1.0, connect_backstop_s=1.0)
        UrRtdeBackend(cfg, probe=False).connect()
        print("returned")
        """
    )
    env = dict(os.environ, PYTHONPATH=str(src) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    t0 = time.monotonic()
    proc = subprocess.run(
        [sys.executable, "-c", code],
        capture_output=True,
        text=True,
        timeout=30,
        env=env,
        check=False,
    )
    waited = time.monotonic() - t0
    assert proc.returncode == 1, (proc.returncode, proc.stdout, proc.stderr[-2000:])
    assert "returned" not in proc.stdout
    assert "Timeout" in proc.stderr and "ur5e/connect.py" in proc.stderr
    assert waited < 2.0 + USER_WAIT_LIMIT_S


@pytest.mark.robot
def test_the_default_factories_pass_arguments_ur_rtde_accepts():
    """A TypeError here would mean our constructor arguments do not match ur_rtde 1.6.5."""
    pytest.importorskip("rtde_control")
    from rehablfd.backends.ur5e.interfaces import ur_rtde_control, ur_rtde_receive

    cfg = UrConfig(host=closed_host(), rt_priority=0)
    for factory in (ur_rtde_control, ur_rtde_receive):
        with pytest.raises(RuntimeError, match="Could not connect"):
            factory(cfg)
