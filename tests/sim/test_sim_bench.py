"""``rehab bench sim`` on a short run: the timed session is the real one (run_session + the
ground-truth hook) and is healthy, and the speedL figures it measures are the robot's. No
timing is asserted (benchmarks are not tests)."""

from __future__ import annotations

import json
import math

import pytest

from rehablfd.cli.main import main

pytestmark = pytest.mark.sim

LATENCY_ATOL_MS = 0.5  # speedL dead time vs the configured 2 ms
TIME_CONSTANT_ATOL_MS = 1.5  # vs the configured 10 ms (the joint PD adds ≈ 0.5 ms)
ACCELERATION_ATOL_M_S2 = 0.1  # vs the 2 m/s² limit
WRIST_IN_HANDLE_MM = 2.0  # ground-truth wrist vs TCP during the session [mm]


def test_bench_sim_quick_times_a_healthy_session_and_reports_the_servo(
    capsys: pytest.CaptureFixture[str],
) -> None:
    assert main(["bench", "sim", "--json", "--quick"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["controller"].startswith("runtime.run_session")
    assert out["fault"] == "" and out["nan_free"]
    assert out["closed_loop_outcome"] in ("timeout", "completed")  # --quick stops at 4 s
    assert out["closed_loop_steps"] >= 1000
    assert math.isfinite(out["realtime_factor"]) and out["realtime_factor"] > 0.0
    assert out["wrist_vs_tcp_max_mm"] < WRIST_IN_HANDLE_MM
    assert out["dls_svd_share"] < 0.1, (
        "away from singularities the servo proves λ = 0 without an SVD"
    )
    assert set(out["stage_cpu_us_per_period"]) == {
        "mujoco_substeps",
        "world_rest",
        "speedl_emulation_and_readings",
        "controller_runtime_and_hook",
    }
    assert abs(out["servo_latency_ms"] - 2.0) < LATENCY_ATOL_MS
    assert abs(out["servo_time_constant_ms"] - 10.0) < TIME_CONSTANT_ATOL_MS
    assert abs(out["servo_acceleration_m_s2"] - 2.0) < ACCELERATION_ATOL_M_S2
