"""Each emulated fault, through the real ur_rtde and the UR5e backend: the backend says why in one
line within the deadline, the arm ends at rest, nothing hangs (the client runs in its own
process with a deadline, tests/backends/emulator_client.py)."""

from __future__ import annotations

import time

import numpy as np
import pytest

pytest.importorskip("rtde_control")
pytest.importorskip("mujoco")

from emulator_harness import running_emulator
from test_ur_emulator import run_client

INJECT_AFTER_S = 0.3
#: fault seen by the backend at most this long after the emulator injected it [s] (generous: the
#: backend detects stale data after max_period_gap_s = 0.1 s in the test client; a real UR: 20 ms)
DETECT_WITHIN_S = 0.6
WATCHDOG_GRACE_S = 0.5
#: readings averaged at each end of the drift window (the F/T noise is per reading)
AVERAGE = 50
#: the drift's expected growth is met within this [N]: the relaxed arm's load changes as the handle
#: moves 2.6 cm, plus the averages' noise
DRIFT_ATOL_N = 1.5


@pytest.mark.parametrize(
    ("fault", "words", "link_lost"),
    [
        # the program stops with the protective stop; which the backend sees first depends on
        # which of ur_rtde's two RTDE connections delivers first: the safety mode or the stopped
        # program on a read, or speedL refused before either shows
        ("protective-stop", "PROTECTIVE_STOP|control script stopped|speedL rejected", False),
        ("script-stop", "script stopped", False),  # on a read, or speedL refused
        ("silent", "no new data", True),
        ("late=0.3", "no new data", True),
        ("drop", "", True),
    ],
)
def test_a_fault_halts_with_its_reason_and_the_arm_at_rest(tmp_path, fault, words, link_lost):
    with running_emulator(tmp_path, "--fault", f"{fault}@{INJECT_AFTER_S}") as emu:
        out = run_client(emu.host, "run", 2.0)
        time.sleep(WATCHDOG_GRACE_S)  # the client is gone: the watchdog (50 ms) ends the program
    assert "fault" in out, out
    assert "\n" not in out["fault"] and any(w in out["fault"] for w in words.split("|")), out[
        "fault"
    ]
    assert out["fault_after_s"] >= INJECT_AFTER_S, out
    stats = emu.stats()
    # timed from the injection itself (time.monotonic is system-wide), not from the client's start:
    # on a loaded machine the emulator's clock falls behind the client's, and the fault comes later
    ((kind, injected_at),) = stats["faults_injected"]
    assert fault.startswith(kind)
    assert 0.0 <= out["fault_monotonic"] - injected_at <= DETECT_WITHIN_S, (
        out["fault_monotonic"] - injected_at
    )
    assert out["link_lost"] is link_lost
    if link_lost:  # nothing more was sent: the controller's watchdog stopped the arm
        assert any(
            "not sent: the link to the controller is lost" in e for e in out["cleanup_errors"]
        )
        # by the watchdog, or (drop) by the stopScript that ur_rtde's own reconnect sends
        assert any("Script Terminated" in m for m in stats["messages"]), stats["messages"]
    assert stats["final_tcp_speed"] < 0.005, stats
    assert stats["runtime_state"] == 1, "the control program must have ended"
    assert emu.returncode == 0


def test_ft_drift_grows_in_the_reading_until_the_sensor_is_zeroed(tmp_path):
    """5 N/s along base z from 0.3 s after the first speedL: what the drift monitor between
    repetitions must catch (robot_session); the backend itself cannot tell drift from effort."""
    with running_emulator(tmp_path, "--fault", f"ft-drift=5@{INJECT_AFTER_S}") as emu:
        out = run_client(emu.host, "run", 1.3)
    assert "fault" not in out, out.get("fault")
    # the drift runs on the controller's clock, which the readings carry: the expectation follows
    # the stamps, not the client's loop time (a loaded machine slows the loop, not the drift)
    t, fz = np.array(out["stamps"]), np.array(out["force_z"])
    since = emu.stats()["ft_drift_since_stamp"]
    assert since is not None and t[0] < since < t[-1], (since, t[0], t[-1])
    before = fz[t < since][-AVERAGE:]
    assert before.size >= 20, before.size
    grown = float(np.mean(fz[-AVERAGE:]) - np.mean(before))
    expected = 5.0 * float(np.mean(t[-AVERAGE:]) - since)  # [N]
    assert grown == pytest.approx(expected, abs=DRIFT_ATOL_N), (grown, expected)
