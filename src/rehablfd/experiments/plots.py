"""Figures the experiments need beyond :mod:`rehablfd.report.plots` (they only draw)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from rehablfd.report.plots import COLORS, _plt, _png


def corridor_samples(
    phases: ArrayLike,
    forces: ArrayLike,
    grid: ArrayLike,
    mean: ArrayLike,
    lower: ArrayLike,
    upper: ArrayLike,
    title: str = "GMR force corridor",
) -> bytes:
    """Paper Fig. 3 (left): calibration samples |f| against the progress, the GMR mean and the
    ±kσ corridor. The x axis is the progress ``1 − s`` normalised to [0, 1]."""
    plt = _plt()
    s = np.asarray(phases, dtype=float)
    g = np.asarray(grid, dtype=float)
    span = max(float(g.max() - g.min()), 1e-9)

    def x_of(v: Any) -> Any:
        return (g.max() - np.asarray(v, dtype=float)) / span

    fig, ax = plt.subplots(figsize=(8, 4))
    ax.plot(
        x_of(s),
        np.asarray(forces),
        ".",
        ms=2,
        color="#777777",
        alpha=0.5,
        label="calibration samples",
    )
    ax.fill_between(
        x_of(g), np.asarray(lower), np.asarray(upper), color="#f4a6a6", alpha=0.4, label="corridor"
    )
    ax.plot(x_of(g), np.asarray(mean), color=COLORS[1], lw=1.8, label="GMR mean")
    ax.plot(x_of(g), np.asarray(upper), "--", color=COLORS[1], lw=1)
    ax.set_xlabel("progress (phase, normalised)")
    ax.set_ylabel("|f| [N]")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title(title)
    return _png(fig)


def amplitude_map(
    forces_n: Sequence[float],
    freqs_hz: Sequence[float],
    ratio: ArrayLike,
    envelope_nhz: float,
    title: str = "Orthogonal admittance: realised / demanded velocity amplitude",
) -> bytes:
    """Passivity sweep: the ratio (F × f grid) with the predicted envelope ``F f = const``."""
    plt = _plt()
    r = np.asarray(ratio, dtype=float)
    fig, ax = plt.subplots(figsize=(7, 4.2))
    f = np.asarray(freqs_hz, dtype=float)
    for k, F in enumerate(forces_n):
        ax.plot(
            f,
            r[k],
            "o-",
            color=COLORS[k % len(COLORS)],
            label=f"F = {F:g} N (envelope at {envelope_nhz / F:.1f} Hz)",
        )
        ax.axvline(envelope_nhz / F, color=COLORS[k % len(COLORS)], ls=":", lw=1)
    ax.axhline(1.0, color="k", lw=0.8)
    ax.set_xscale("log")
    ax.set_xlabel("frequency [Hz]")
    ax.set_ylabel("realised / demanded amplitude")
    ax.set_ylim(0, 1.15)
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8)
    ax.set_title(title)
    return _png(fig)


def paths_overlay(
    paths: Mapping[str, ArrayLike],
    title: str,
    dims: tuple[int, int] = (0, 2),
    labels: tuple[str, str] = ("x (right) [cm]", "z (up) [cm]"),
) -> bytes:
    """Paths (n, 3) [m] in one plane, aligned at their starting points (paper Fig. 3 right)."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6, 5))
    styles = ("-", "--", ":", "-.")
    for k, (name, p) in enumerate(paths.items()):
        a = (np.asarray(p, dtype=float) - np.asarray(p, dtype=float)[0]) * 100.0
        ax.plot(
            a[:, dims[0]],
            a[:, dims[1]],
            styles[k % 4],
            color=COLORS[k % len(COLORS)],
            lw=1.8,
            label=name,
        )
    ax.set_xlabel(labels[0])
    ax.set_ylabel(labels[1])
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title(title)
    return _png(fig)
