"""The numbers of a simulated session (``summary.json``), from its log and its ground truth.

Every key is documented in docs/experiments.md. Distances compare shapes, not timings: the
executed wrist path is compared with the reference *polyline* (:func:`rehablfd.analysis.
distances_to_polyline`), so a slower or paused execution of the right path has no error.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rehablfd import analysis
from rehablfd.experiments import kinematics
from rehablfd.learning.reference import ReferencePath
from rehablfd.runtime import ModeCode, Outcome, SessionResult

Array = NDArray[np.float64]


def motion_reversal_times(log: Mapping[str, ArrayLike]) -> list[float]:
    """Time [s] from the first violating sample of each violation episode to the first step at
    which the phase actually moves back (``ṡ > 0``): the *motion* reversal onset, which includes
    the deceleration of the forward motion (``analysis.reaction_times`` measures the decision).
    An episode whose force comes back inside before the phase turns round counts no time."""
    t = np.asarray(log["t"], dtype=float)
    f = np.asarray(log["f_norm"], dtype=float)
    hi = np.asarray(log["corridor_hi"], dtype=float)
    st = np.asarray(log["state"], dtype=float)
    sd = np.asarray(log["s_dot"], dtype=float)
    out: list[float] = []
    i, n = 1, t.size
    while i < n:
        if st[i - 1] == ModeCode.FORWARD and np.isfinite(hi[i]) and f[i] > hi[i]:
            j = i
            while j < n and st[j] == ModeCode.REVERSING and not sd[j] > 0.0:
                j += 1
            if j < n and st[j] == ModeCode.REVERSING:
                out.append(float(t[j] - t[i]))  # else: the episode ended before the motion reversed
            while j < n and st[j] != ModeCode.FORWARD:
                j += 1
            i = j + 1
        else:
            i += 1
    return out


def _finite(x: float) -> float | None:
    return float(x) if math.isfinite(x) else None


def session_summary(
    result: SessionResult,
    ground_truth: Mapping[str, Array],
    path: ReferencePath,
    demo_positions: ArrayLike,
    *,
    limb_length: float,
    demo_limb_length: float,
    main_joint: str | None,
    side: float = 1.0,
    repetition_results: Sequence[SessionResult] = (),
) -> dict[str, Any]:
    """The summary dict of a session (JSON-ready: NaN becomes None)."""
    log = result.log
    wrist = np.asarray(ground_truth["wrist_body"], dtype=float)
    ref = path.positions
    demo = np.asarray(demo_positions, dtype=float)
    reps = list(repetition_results) or [result]
    have_path = wrist.shape[0] >= 2
    rom_deg = rom_demo = rom_geo = math.nan
    if main_joint is not None and have_path:
        if main_joint in ground_truth:
            rom_deg = analysis.rom(ground_truth[main_joint])
        rom_geo = analysis.rom(kinematics.joint_angle_deg(main_joint, wrist, limb_length, side))
        rom_demo = analysis.rom(
            kinematics.joint_angle_deg(main_joint, demo, demo_limb_length, side)
        )
    f_t = np.asarray(log["f_t"], dtype=float)
    summary: dict[str, Any] = {
        "outcome": result.outcome,
        "halted": result.outcome == Outcome.HALTED,
        "halt_reason": result.halt_reason,
        "duration_s": float(result.duration_s),
        "repetition_durations_s": [float(r.duration_s) for r in reps],
        "steps": int(result.steps),
        "overruns": int(result.overruns),
        "compute_us_p99": _finite(result.compute_us.get("p99", math.nan)),
        "reproduction_rmse_m": _finite(analysis.path_rmse(wrist, ref)) if have_path else None,
        "reproduction_rmse_demo_m": _finite(analysis.path_rmse(wrist, demo)) if have_path else None,
        "max_tunnel_deviation_m": _finite(analysis.max_deviation(wrist, ref))
        if have_path
        else None,
        "max_controller_tunnel_dev_m": _finite(float(np.nanmax(log["tunnel_dev"])))
        if result.steps
        else None,
        "path_length_m": analysis.polyline_length(wrist, 1e-3),
        "reach_ratio": analysis.reach_ratio(wrist, limb_length),
        "reach_ratio_reference": analysis.reach_ratio(ref, limb_length),
        "reach_ratio_demo": analysis.reach_ratio(demo, demo_limb_length),
        "main_joint": main_joint,
        "rom_deg": _finite(rom_deg),
        "rom_geometric_deg": _finite(rom_geo),
        "rom_demo_deg": _finite(rom_demo),
        "reversals": analysis.reversal_count(log),
        "reaction_time_s": analysis.reaction_times(log),
        "motion_reversal_time_s": motion_reversal_times(log),
        "progress_final": _finite(float(log["progress"][-1])) if result.steps else None,
        "peak_force_n": _finite(analysis.peak_force(log)) if result.steps else None,
        "peak_f_t_n": _finite(float(np.nanmax(f_t))) if result.steps else None,
        "peak_f_o_n": _finite(float(np.nanmax(log["f_o"]))) if result.steps else None,
        "events": [{"t": e.t, "kind": e.kind.value, "detail": e.detail} for e in result.events],
    }
    return summary
