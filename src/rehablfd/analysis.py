"""Metrics of a session, computed from its log (pure functions; the plots only draw them).

Paper §IV figures: reproduction error (cm), reach ratio R = D / L, ROM of the main joint angle,
maximum tunnel deviation, reaction time from a corridor violation to the reversal onset.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rehablfd.runtime.log import ModeCode

Array = NDArray[np.float64]


def polyline_length(points: ArrayLike, min_step_m: float = 0.0) -> float:
    """Length of a polyline [m]. ``min_step_m`` > 0 resamples first so that sensor jitter of
    sub-millimetre steps does not inflate the length (a point is kept once it is that far from
    the last kept one)."""
    p = np.asarray(points, dtype=float)
    if p.shape[0] < 2:
        return 0.0
    if min_step_m > 0.0:
        kept = [p[0]]
        for x in p[1:]:
            if np.linalg.norm(x - kept[-1]) >= min_step_m:
                kept.append(x)
        if np.linalg.norm(p[-1] - kept[-1]) > 0:
            kept.append(p[-1])
        p = np.asarray(kept)
    return float(np.sum(np.linalg.norm(np.diff(p, axis=0), axis=1)))


def distances_to_polyline(points: ArrayLike, polyline: ArrayLike) -> Array:
    """Distance [m] of each point (n, 3) to the nearest point of a polyline (m, 3) (segments, not
    only vertices). Pace-independent: compares shapes, not timings."""
    p = np.asarray(points, dtype=float).reshape(-1, 3)
    line = np.asarray(polyline, dtype=float).reshape(-1, 3)
    if line.shape[0] == 0:
        return np.full(p.shape[0], np.nan)
    if line.shape[0] == 1:  # a path that never left its start (a session halted at once)
        return np.linalg.norm(p - line[0], axis=1)
    a, b = line[:-1], line[1:]
    ab = b - a
    denom = np.maximum(np.sum(ab * ab, axis=1), 1e-18)
    out = np.empty(p.shape[0])
    chunk = 256
    for i in range(0, p.shape[0], chunk):
        q = p[i : i + chunk, None, :]
        u = np.clip(np.sum((q - a[None]) * ab[None], axis=2) / denom[None], 0.0, 1.0)
        closest = a[None] + u[..., None] * ab[None]
        out[i : i + chunk] = np.min(np.linalg.norm(q - closest, axis=2), axis=1)
    return out


def path_rmse(executed: ArrayLike, reference: ArrayLike) -> float:
    """RMS of the executed points' distances to the reference polyline [m]."""
    d = distances_to_polyline(executed, reference)
    return float(np.sqrt(np.mean(d**2))) if d.size else float("nan")


def max_deviation(executed: ArrayLike, reference: ArrayLike) -> float:
    """Largest distance of the executed points from the reference polyline [m]."""
    d = distances_to_polyline(executed, reference)
    return float(np.max(d)) if d.size else float("nan")


def reach_ratio(points: ArrayLike, limb_length: float, min_step_m: float = 1e-3) -> float:
    """R = D / L: path length over limb length (paper §IV-A-2)."""
    return polyline_length(points, min_step_m) / float(limb_length)


def rom(angles_deg: ArrayLike) -> float:
    """Range of motion [deg] of an angle series: max - min (NaNs ignored)."""
    a = np.asarray(angles_deg, dtype=float)
    a = a[np.isfinite(a)]
    return float(a.max() - a.min()) if a.size else float("nan")


def reaction_times(log: Mapping[str, ArrayLike]) -> list[float]:
    """Time [s] from the first violating sample of each violation episode (|f| above the corridor's
    upper limit while moving forward) to the first step in REVERSING state.

    The log's ``state`` of a step is the mode *after* it, so a reversal commanded in the same step
    as the violation gives 0 s; one step later gives one period."""
    t = np.asarray(log["t"], dtype=float)
    f = np.asarray(log["f_norm"], dtype=float)
    hi = np.asarray(log["corridor_hi"], dtype=float)
    st = np.asarray(log["state"], dtype=float)
    out: list[float] = []
    i, n = 1, t.size
    while i < n:
        prev_forward = st[i - 1] == ModeCode.FORWARD
        if prev_forward and np.isfinite(hi[i]) and f[i] > hi[i]:
            j = i
            while j < n and st[j] != ModeCode.REVERSING and st[j] != ModeCode.HALTED:
                j += 1
            if j < n and st[j] == ModeCode.REVERSING:
                out.append(float(t[j] - t[i]))
            while j < n and st[j] != ModeCode.FORWARD:
                j += 1
            i = j + 1
        else:
            i += 1
    return out


def reversal_count(log: Mapping[str, ArrayLike]) -> int:
    """Number of FORWARD → REVERSING transitions."""
    st = np.asarray(log["state"], dtype=float)
    return int(np.sum((st[1:] == ModeCode.REVERSING) & (st[:-1] != ModeCode.REVERSING)))


def positions(log: Mapping[str, ArrayLike], prefix: str = "") -> Array:
    """(n, 3) positions from a log's x, y, z (or x_ref, ... with ``suffix='_ref'``)."""
    return np.column_stack([np.asarray(log[f"{c}{prefix}"], dtype=float) for c in ("x", "y", "z")])


def force_norms(log: Mapping[str, ArrayLike]) -> Array:
    """|f| [N] per row: the ``f_norm`` column, and ``‖(fx, fy, fz)‖`` where it is NaN (a halting
    row written before the halt recorded its force, or a step that evaluated no law)."""
    f = np.asarray(log["f_norm"], dtype=float).copy()
    gap = ~np.isfinite(f)
    if gap.any():
        xyz = np.column_stack([np.asarray(log[c], dtype=float) for c in ("fx", "fy", "fz")])
        f[gap] = np.linalg.norm(xyz[gap], axis=1)
    return f


def peak_force(log: Mapping[str, ArrayLike]) -> float:
    """Largest measured |f| of a log [N] (:func:`force_norms`; NaN for an empty log)."""
    f = force_norms(log)
    f = f[np.isfinite(f)]
    return float(f.max()) if f.size else float("nan")


def _finite_or_none(x: float) -> float | None:
    return float(x) if np.isfinite(x) else None


def _last_finite(values: ArrayLike) -> float | None:
    v = np.asarray(values, dtype=float)
    v = v[np.isfinite(v)]
    return float(v[-1]) if v.size else None


def log_summary(log: Mapping[str, ArrayLike]) -> dict[str, object]:
    """What a 500 Hz log alone says about a session (JSON-ready: NaN becomes None): the summary of
    a session that ended without writing its own (killed, interrupted, a robot session).

    Keys: ``steps``, ``duration_s`` (first to last logged row [s]), ``log_end_t`` (controller
    time of the last row [s]), ``progress_final``, ``peak_force_n``, ``peak_f_t_n``,
    ``peak_f_o_n``, ``max_controller_tunnel_dev_m``, ``reversals``, ``reaction_time_s``,
    ``summary_source`` = ``"log"``. ``progress_final`` is the last finite progress (a halting
    row has none).
    """
    t = np.asarray(log["t"], dtype=float)
    n = int(t.size)

    def peak(name: str) -> float | None:
        v = np.asarray(log[name], dtype=float)
        v = v[np.isfinite(v)]
        return float(v.max()) if v.size else None

    return {
        "summary_source": "log",
        "steps": n,
        "duration_s": float(t[-1] - t[0]) if n else 0.0,
        "log_end_t": float(t[-1]) if n else None,
        "progress_final": _last_finite(log["progress"]),
        "peak_force_n": _finite_or_none(peak_force(log)) if n else None,
        "peak_f_t_n": peak("f_t") if n else None,
        "peak_f_o_n": peak("f_o") if n else None,
        "max_controller_tunnel_dev_m": peak("tunnel_dev") if n else None,
        "reversals": reversal_count(log) if n else 0,
        "reaction_time_s": reaction_times(log) if n else [],
    }
