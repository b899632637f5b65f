"""``rehab bench control``: the full 500 Hz step, timed over >= 100 000 steps in one run.

What is timed is one call of :func:`rehablfd.control.step.step` with realistic inputs: a
2 000-knot reference path (a 0.6 m shoulder-abduction-like arc, starting and ending at rest,
with a turning orientation), the lookup-table GMR corridor (:class:`ForceCorridor`, 4 097
points), and a simulated patient whose tangential effort varies slowly, who pushes on the tunnel
walls, and who resists hard every few seconds (so the run contains reversals and resumptions).
The TCP is a kinematic robot that integrates each command (outside the timed region). The step
includes the reference-path sample at the new phase, the force decomposition, the phase update,
the admittance, the corridor query, the supervisor and the limits.

The same process times, on the same phases, :meth:`ReferencePath.sample` alone (the split of
the budget) and the peer: ``movement_primitives.dmp.CartesianDMP.step`` (one integration step
of a Cartesian DMP, doing only the reference generation).
"""

from __future__ import annotations

import gc
import math
import os
import platform
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from rehablfd.control import (
    ControllerParams,
    EventKind,
    Measurement,
    Mode,
    assisted,
    initial_state,
    step,
)
from rehablfd.control.params import CONTROL_PERIOD_S
from rehablfd.geometry import quaternion as quat
from rehablfd.learning.corridor import ForceCorridor
from rehablfd.learning.reference import ReferencePath

DT = CONTROL_PERIOD_S
TAU = 6.0
ALPHA_S = 3.0


def _demo_path(n: int = 2000) -> ReferencePath:
    s = np.exp(-ALPHA_S * np.linspace(0.0, 1.0, n))
    u = np.linspace(0.0, 1.0, n)
    mj = 10 * u**3 - 15 * u**4 + 6 * u**5
    th = 0.5 * math.pi * mj
    pos = np.c_[0.38 * np.sin(th), 0.05 * mj, -0.38 * np.cos(th)]
    q = quat.from_rotvec(np.c_[np.zeros(n), -th, 0.3 * mj])
    return ReferencePath(s, pos, q)


def _corridor() -> ForceCorridor:
    grid = np.linspace(math.exp(-ALPHA_S), 1.0, 4097)
    means = 8.0 + 4.0 * np.sin(3.0 * grid)
    return ForceCorridor(float(grid[0]), 1.0, means, np.full_like(grid, 2.0), 5.0)


def _patient(k: int, tangent: tuple[float, float, float]) -> np.ndarray:
    """Tangential effort 0..20 N, a 3 Hz orthogonal push of 6 N, a hard resistance of 25 N for
    0.3 s every 4 s (a corridor violation), and 0.3 N sensor noise."""
    t = k * DT
    u = np.asarray(tangent)
    side = np.cross(u, (0.0, 0.0, 1.0))
    ns = float(np.linalg.norm(side))
    side = side / ns if ns > 1e-9 else np.array([1.0, 0.0, 0.0])
    effort = 10.0 + 10.0 * math.sin(0.7 * t)
    if t % 4.0 > 3.7:
        effort = -25.0
    noise = 0.3 * math.sin(917.0 * t) * np.array([1.0, -0.5, 0.7])
    return np.asarray(effort * u + 6.0 * math.sin(6.0 * math.pi * t) * side + noise)


def _percentiles(ns: np.ndarray) -> tuple[float, float, float, float]:
    us = ns / 1e3
    return (
        float(np.percentile(us, 50)),
        float(np.percentile(us, 99)),
        float(np.max(us)),
        float(np.mean(us)),
    )


def _scenario(
    n_steps: int, clock: Callable[[], int]
) -> tuple[np.ndarray, np.ndarray, dict[str, int]]:
    """Run the closed loop for ``n_steps``, timing each ``step`` call with ``clock`` [ns].

    Returns the per-step times [ns], the phase at each step, and counts of what happened.
    """
    path = _demo_path()
    corridor = _corridor()
    params = ControllerParams(mode=assisted(), tau=TAU, k_restore=1.0)
    start = path.sample(path.s_start)
    pos, q = start.position.copy(), start.quaternion.copy()
    state = initial_state(path, 0.0)
    times = np.empty(n_steps, dtype=np.int64)
    phases = np.empty(n_steps)
    counts = {"reversals": 0, "halts": 0, "finished": 0, "onset_steps_max": -1}
    violation_at = -1
    for k in range(n_steps):
        m = Measurement(k * DT, pos.copy(), q.copy(), _patient(k, state.tangent))
        t0 = clock()
        res = step(state, m, params, path, corridor, DT)
        times[k] = clock() - t0
        phases[k] = state.s
        for e in res.events:
            if e.kind is EventKind.VIOLATION:
                violation_at = k
            elif e.kind is EventKind.REVERSAL_START:
                counts["reversals"] += 1
                counts["onset_steps_max"] = max(counts["onset_steps_max"], k - violation_at)
            elif e.kind is EventKind.HALT:
                counts["halts"] += 1
        state = res.state
        pos = pos + res.command.linear * DT
        q = quat.normalize(quat.multiply(quat.from_rotvec(res.command.angular * DT), q))
        if state.mode in (Mode.FINISHED, Mode.HALTED):
            counts["finished"] += state.mode is Mode.FINISHED
            pos, q = start.position.copy(), start.quaternion.copy()
            state = initial_state(path, (k + 1) * DT)
    return times, phases, counts


def _time_controller(n_steps: int) -> dict[str, Any]:
    clock = time.perf_counter_ns
    times, phases, counts = _scenario(n_steps, clock)
    p50, p99, pmax, mean = _percentiles(times)
    path, corridor = _demo_path(), _corridor()
    sample_times = np.empty(n_steps, dtype=np.int64)
    sample = path.sample
    for k in range(n_steps):
        s = float(phases[k])
        t0 = clock()
        sample(s)
        sample_times[k] = clock() - t0
    corridor_times = np.empty(min(n_steps, 20000), dtype=np.int64)
    for k in range(corridor_times.shape[0]):
        s = float(phases[k])
        t0 = clock()
        corridor.limits(s)
        corridor_times[k] = clock() - t0
    sample_p50 = float(np.percentile(sample_times / 1e3, 50))
    return {
        "n_steps": n_steps,
        "step_p50_us": p50,
        "step_p99_us": p99,
        "step_max_us": pmax,
        "step_mean_us": mean,
        "step_p99_budget_fraction": p99 / (DT * 1e6),
        "reference_sample_p50_us": sample_p50,
        "reference_sample_p99_us": float(np.percentile(sample_times / 1e3, 99)),
        "corridor_limits_p50_us": float(np.percentile(corridor_times / 1e3, 50)),
        "step_without_sample_p50_us": p50 - sample_p50,
        "n_reversals": counts["reversals"],
        "n_exercises_finished": counts["finished"],
        "n_halts": counts["halts"],
        "reversal_onset_steps_max": counts["onset_steps_max"],
        "load_average_1min": os.getloadavg()[0] if hasattr(os, "getloadavg") else None,
        "cpu_count": os.cpu_count(),
    }


def _time_movement_primitives(n_steps: int) -> float:
    """Median [us] of ``movement_primitives`` ``CartesianDMP.step`` on the same demonstration."""
    from movement_primitives.dmp import CartesianDMP  # peer: imported only here

    path = _demo_path()
    n = 1000
    t = np.linspace(0.0, TAU, n)
    s = np.exp(-ALPHA_S * t / TAU)
    y = np.array([np.r_[sm.position, sm.quaternion] for sm in map(path.sample, s)])
    dmp = CartesianDMP(execution_time=TAU, dt=DT, n_weights_per_dim=30)
    dmp.imitate(t, y)
    dmp.configure(start_y=y[0], goal_y=y[-1])
    last_y, last_yd = y[0].copy(), np.zeros(6)
    times = np.empty(n_steps, dtype=np.int64)
    clock = time.perf_counter_ns
    steps_per_run = int(TAU / DT)
    for k in range(n_steps):
        if k % steps_per_run == 0:
            dmp.reset()
            dmp.configure(start_y=y[0], goal_y=y[-1])
            last_y, last_yd = y[0].copy(), np.zeros(6)
        t0 = clock()
        last_y, last_yd = dmp.step(last_y, last_yd)
        times[k] = clock() - t0
    return float(np.median(times) / 1e3)


def run(quick: bool = False) -> dict[str, Any]:
    """Time the control step (>= 100 000 steps; 5 000 with ``quick``) and the peer's DMP step."""
    n_steps = 5_000 if quick else 100_000
    figures: dict[str, Any] = {"suite": "control", "python": platform.python_version()}
    # as the runtime does before its loop: collect once and freeze the setup's objects, so the
    # cyclic collector does not walk them inside the 2 ms period (the collector stays enabled)
    gc.collect()
    gc.freeze()
    try:
        figures.update(_time_controller(n_steps))
    finally:
        gc.unfreeze()
    try:
        peer = _time_movement_primitives(2_000 if quick else 20_000)
    except ImportError:
        figures["step_us_movement_primitives"] = None
        figures["step_speedup_vs_movement_primitives_step"] = None
    else:
        figures["step_us_movement_primitives"] = peer
        figures["step_speedup_vs_movement_primitives_step"] = peer / figures["step_p50_us"]
    figures["gc"] = "enabled, setup objects frozen (gc.freeze)"
    return figures
