"""The UR5e controller emulator driven by the REAL ur_rtde 1.6.5 over TCP on 127.0.0.x.

Each test starts ``rehab emulate-ur5e`` in a subprocess (tests/backends/emulator_harness.py) and
drives it either with ur_rtde in this process (after the socket probes, which bound a silent
server) or with tests/backends/emulator_client.py in a subprocess with a timeout. Every server
stops itself (idle timeout, SIGTERM); no test waits on wall-clock speed beyond generous deadlines.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("rtde_receive")
pytest.importorskip("mujoco")

from emulator_harness import emulator_env, running_emulator

from rehablfd.backends.ur5e.connect import probe_controller

CLIENT = Path(__file__).with_name("emulator_client.py")
CLIENT_DEADLINE_S = 60.0


def run_client(host: str, scenario: str, seconds: float = 1.0) -> dict:
    """tests/backends/emulator_client.py against ``host``; its JSON result (asserts it exited)."""
    proc = subprocess.run(
        [sys.executable, str(CLIENT), host, scenario, str(seconds)],
        capture_output=True,
        check=False,
        text=True,
        timeout=CLIENT_DEADLINE_S,
        env=emulator_env(),
    )
    lines = [ln for ln in proc.stdout.splitlines() if ln.startswith("{")]
    assert proc.returncode == 0 and lines, (
        f"client exit {proc.returncode}: {proc.stdout[-800:]} {proc.stderr[-1500:]}"
    )
    return json.loads(lines[-1])


def test_the_real_receive_interface_decodes_what_the_emulator_serves(tmp_path):
    """58 outputs at 500 Hz, each decoded with ur_rtde's own type table: a field packed with
    another type would read as garbage without any error."""
    import rtde_receive

    with running_emulator(tmp_path) as emu:
        probe_controller(emu.host, 5.0, control=False)
        r = rtde_receive.RTDEReceiveInterface(emu.host)
        try:
            assert r.isConnected()
            pose = np.array(r.getActualTCPPose())
            assert (
                pose.shape == (6,) and np.all(np.isfinite(pose)) and np.linalg.norm(pose[:3]) < 1.5
            )
            assert np.linalg.norm(pose[3:]) <= math.pi + 1e-9  # a UR rotation vector
            assert (r.getSafetyMode(), r.getRobotMode(), r.getRuntimeState()) == (1, 7, 1)
            assert r.getSpeedScaling() == 1.0
            assert np.all(np.isfinite(r.getActualTCPForce())) and np.all(
                np.isfinite(r.getActualQ())
            )
            assert (
                r.getSafetyStatusBits() == 1 and r.getRobotStatus() == 1
            )  # normal; power on, no program
            stamps = []
            end = time.monotonic() + 0.4
            while time.monotonic() < end:
                stamps.append(r.getTimestamp())
                time.sleep(0.001)
            steps = np.diff(np.unique(stamps))
            assert len(steps) >= 40, "the stamp must advance (500 Hz; 0.4 s)"
            np.testing.assert_allclose(
                steps / 0.002, np.round(steps / 0.002), atol=1e-6
            )  # whole 2 ms periods
        finally:
            r.disconnect()
    assert emu.returncode == 0


def test_the_backend_moves_the_mujoco_arm_and_stops_it(tmp_path):
    """speedL at 20 mm/s through the real client moves the simulated arm by speed x time (less
    the 0.5 m/s² ramp), speedStop brings it to rest, and every call the backend makes is one the
    emulated script answers: setPayload 17, setWatchdog 35, speedL 10, speedStop 15, stopScript 255."""
    with running_emulator(tmp_path) as emu:
        out = run_client(emu.host, "stop", 0.6)
    assert "fault" not in out, out
    stats = emu.stats()
    # the arm moves on the controller's clock (the stamps), from the period that ran the first
    # speedL, less the ramp (0.02 m/s / 0.5 m/s² = 40 ms at half speed); a period the emulator
    # skipped (too late to catch up) advances the clock, not the arm
    commanded_s = out["last_stamp"] - stats["first_speedl_stamp"]
    expected = 0.02 * (commanded_s - 0.02)  # [m]
    frozen = 0.02 * stats["skipped_periods"] * 0.002  # [m]
    assert expected - frozen - 0.002 <= out["moved"][1] <= expected + 0.002, (
        out["moved"],
        expected,
        frozen,
    )
    assert abs(out["moved"][0]) < 0.002 and abs(out["moved"][2]) < 0.002
    assert out["stop_s"] < 1.0
    assert {"17", "35", "10", "15", "255"} <= set(stats["commands"]), stats["commands"]
    assert stats["bad_packages"] == 0 and stats["programs_started"] == 1
    assert stats["final_tcp_speed"] < 0.005
    assert emu.returncode == 0 and "stopped (signal SIGTERM)" in emu.text


def test_zeroing_the_ft_sensor_takes_the_offset_out(tmp_path):
    with running_emulator(tmp_path) as emu:
        out = run_client(emu.host, "zero", 0.1)
    assert np.linalg.norm(out["zeroed_force"]) < 3.0  # sensor noise 0.8 N per axis  [N]


def test_a_hung_client_is_stopped_by_the_controllers_watchdog(tmp_path):
    """The Python process stops for 0.5 s while the arm moves: the emulated script's watchdog
    (setWatchdog 20 Hz) stops the program within 50 ms, and the backend says so on its next read."""
    with running_emulator(tmp_path) as emu:
        out = run_client(emu.host, "hang", 1.0)
    assert "control script stopped" in out["fault"] or "missed deadline" in out["fault"], out
    stats = emu.stats()
    assert stats["watchdog_stops"] == 1
    assert any("RTDE watchdog" in m for m in stats["messages"])
    assert stats["final_tcp_speed"] < 0.005


def test_the_emulator_stops_by_itself_without_a_client(tmp_path):
    with running_emulator(tmp_path, idle_timeout=1.0) as emu:
        rc = emu.wait_exit(15.0)
    assert rc == 0, emu.text
    assert "idle for 1 s without a client" in emu.stats()["stop_reason"]


def test_the_emulator_refuses_any_address_but_loopback(tmp_path):
    proc = subprocess.run(
        [sys.executable, "-m", "rehablfd.cli.main", "emulate-ur5e", "--host", "10.0.0.2"],
        capture_output=True,
        check=False,
        text=True,
        timeout=60,
        env=emulator_env(),
        cwd=tmp_path,
    )
    assert proc.returncode in (1, 2)
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "loopback" in lines[0] and "Traceback" not in proc.stderr
