"""``rehab bench robot``: the 500 Hz loop through the REAL ur_rtde 1.6.5, against the controller
emulator (``rehab emulate-ur5e``, started here in a subprocess on a free 127.0.0.x address).

Figures (the budget is one period, 2 ms):

* ``loop_period_ms_p50/p99`` — wall time between two ``wait_period`` returns of
  :class:`~rehablfd.backends.ur5e.rtde.UrRtdeBackend` (read, speedL, waitPeriod), and
  ``missed_periods``: periods longer than 1.5 × 2 ms (the backend's own overrun count);
* ``read_us`` / ``speedl_us`` — the calls' own cost on this side;
* ``command_round_trip_ms_p50/p99`` — from ``speedL`` with a new twist until the emulator's
  ``target_TCP_speed`` shows it in the client's receive data (client → RTDE → the emulated
  script's next period → data package → client);
* ``set_payload_round_trip_ms`` — a non-real-time command (ready → done → cleared → ready);
* the emulator's own timing: late and skipped periods, worst lateness.

The emulator's figures depend on the machine's load (2 shared cores here): they are figures, not
limits; nothing asserts a time.
"""

from __future__ import annotations

import json
import os
import platform
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

PERIOD_S = 0.002
ROUND_TRIP_EVERY = 25  # periods between two distinct speed commands


def _start_emulator(host: str, stats: Path) -> subprocess.Popen[str]:
    cmd = [
        sys.executable,
        "-m",
        "rehablfd.cli.main",
        "emulate-ur5e",
        "--host",
        host,
        "--idle-timeout",
        "10",
        "--realtime",
        "--stats-out",
        str(stats),
    ]
    proc = subprocess.Popen(
        cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, bufsize=1
    )
    assert proc.stdout is not None
    end = time.monotonic() + 30.0
    for line in proc.stdout:
        if "serving a UR5e" in line:
            return proc
        if time.monotonic() > end:
            break
    proc.kill()
    raise RuntimeError("the emulator did not start")


def _pct(values: list[float], scale: float) -> tuple[float, float]:
    a = np.asarray(values, dtype=float) * scale
    return (
        (float(np.percentile(a, 50)), float(np.percentile(a, 99)))
        if a.size
        else (float("nan"), float("nan"))
    )


def run(quick: bool = False) -> dict[str, Any]:
    """Run the suite; ``quick`` runs 1000 periods instead of 5000."""
    from rehablfd.backends.ur5e.config import UrConfig
    from rehablfd.backends.ur5e.rtde import UrRtdeBackend

    n = 1000 if quick else 5000
    from rehablfd.backends.ur5e.emulator.server import free_loopback_host

    host = free_loopback_host()
    with tempfile.TemporaryDirectory() as tmp:
        stats_path = Path(tmp) / "stats.json"
        proc = _start_emulator(host, stats_path)
        try:
            backend = UrRtdeBackend(UrConfig(host=host, max_period_gap_s=0.25))
            t0 = time.perf_counter()
            backend.connect()
            connect_s = time.perf_counter() - t0
            # the bench reads target_TCP_speed and sends setPayload on ur_rtde's interfaces directly
            recv: Any = backend._recv
            ctrl: Any = backend._ctrl
            assert recv is not None and ctrl is not None
            payload = []
            for _ in range(5 if quick else 20):
                t = time.perf_counter()
                ctrl.setPayload(0.3, [0.0, 0.0, 0.05])
                payload.append(time.perf_counter() - t)
            reads, sends, periods, trips = [], [], [], []
            pending: tuple[float, float] | None = None
            last = time.perf_counter()
            for k in range(n):
                t = time.perf_counter()
                backend.read()
                reads.append(time.perf_counter() - t)
                if pending is not None and abs(recv.getTargetTCPSpeed()[1] - pending[0]) < 1e-9:
                    trips.append(time.perf_counter() - pending[1])
                    pending = None
                vy = 0.005 + 0.001 * ((k // ROUND_TRIP_EVERY) % 5)
                t = time.perf_counter()
                backend.send(np.array([0.0, vy, 0.0, 0.0, 0.0, 0.0]), 0.5)
                sends.append(time.perf_counter() - t)
                if k % ROUND_TRIP_EVERY == 0 and pending is None:
                    pending = (vy, t)
                backend.wait_period()
                now = time.perf_counter()
                periods.append(now - last)
                last = now
                if backend.fault:
                    break
            fault = backend.fault
            missed = backend.overruns
            backend.disconnect()
        finally:
            if proc.poll() is None:
                proc.send_signal(signal.SIGTERM)
            try:
                proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait(timeout=10)
        emu = json.loads(stats_path.read_text()) if stats_path.exists() else {}
    p50, p99 = _pct(periods[1:], 1e3)
    r50, r99 = _pct(reads, 1e6)
    s50, s99 = _pct(sends, 1e6)
    c50, c99 = _pct(trips, 1e3)
    pl50, pl99 = _pct(payload, 1e3)
    return {
        "client": "ur_rtde 1.6.5 (real) through UrRtdeBackend",
        "period_budget_ms": PERIOD_S * 1e3,
        "periods": len(periods),
        "fault": fault,
        "connect_s": connect_s,
        "loop_period_ms_p50": p50,
        "loop_period_ms_p99": p99,
        "loop_period_ms_max": float(np.max(periods[1:]) * 1e3)
        if len(periods) > 1
        else float("nan"),
        "missed_periods": missed,
        "missed_share": missed / max(1, len(periods)),
        "read_us_p50": r50,
        "read_us_p99": r99,
        "speedl_us_p50": s50,
        "speedl_us_p99": s99,
        "command_round_trip_ms_p50": c50,
        "command_round_trip_ms_p99": c99,
        "command_round_trips": len(trips),
        "set_payload_round_trip_ms_p50": pl50,
        "set_payload_round_trip_ms_p99": pl99,
        "emulator_periods": emu.get("periods"),
        "emulator_late_periods": emu.get("late_periods"),
        "emulator_skipped_periods": emu.get("skipped_periods"),
        "emulator_max_lateness_ms": emu.get("max_lateness_ms"),
        "emulator_tick_compute_ms_p99": emu.get("tick_compute_ms_p99"),
        "emulator_realtime": emu.get("realtime_error") == "" and bool(emu.get("realtime_priority")),
        "cpus": os.cpu_count(),
        "load_average_1min": os.getloadavg()[0],
        "machine": platform.machine(),
        "python": platform.python_version(),
    }
