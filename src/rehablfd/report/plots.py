"""Figures in the style of the paper's Figs. 3-7. Plots only draw: every number is computed
elsewhere and passed in. Each function returns PNG bytes (matplotlib's Agg backend, no display).
"""

from __future__ import annotations

import io
from collections.abc import Mapping, Sequence

import numpy as np
from numpy.typing import ArrayLike

COLORS = ("#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#8c564b", "#17becf")


def _plt():  # type: ignore[no-untyped-def]
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _png(fig) -> bytes:  # type: ignore[no-untyped-def]
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110, bbox_inches="tight")
    _plt().close(fig)
    return buf.getvalue()


def image_png(rgb: ArrayLike, title: str = "") -> bytes:
    """An RGB image (H, W, 3) uint8 as a PNG figure."""
    plt = _plt()
    img = np.asarray(rgb)
    fig, ax = plt.subplots(figsize=(6.4, 6.4 * img.shape[0] / img.shape[1]))
    ax.imshow(img)
    ax.set_axis_off()
    if title:
        ax.set_title(title)
    return _png(fig)


def shade(
    ax, t: np.ndarray, mask: np.ndarray, color: str = "#f4a6a6", label: str | None = None
) -> None:  # type: ignore[no-untyped-def]
    """Shade the time spans where ``mask`` is true."""
    if not np.any(mask):
        return
    edges = np.flatnonzero(np.diff(np.concatenate(([0], mask.astype(int), [0]))))
    for k, (a, b) in enumerate(zip(edges[::2], edges[1::2])):
        ax.axvspan(
            t[a],
            t[min(b, len(t) - 1)],
            color=color,
            alpha=0.45,
            lw=0,
            label=label if k == 0 else None,
        )


def paths_3views(
    paths: Mapping[str, ArrayLike], title: str = "Wrist path in the body frame"
) -> bytes:
    """Body-frame paths (n, 3) [m] in three orthographic views, in cm."""
    plt = _plt()
    fig, axes = plt.subplots(1, 3, figsize=(13, 4.2))
    views = (
        (0, 1, "x (right) [cm]", "y (forward) [cm]"),
        (0, 2, "x (right) [cm]", "z (up) [cm]"),
        (1, 2, "y (forward) [cm]", "z (up) [cm]"),
    )
    styles = ("-", "--", "-", ":", "-.", "-", "--")
    for ax, (i, j, xl, yl) in zip(axes, views):
        for k, (label, p) in enumerate(paths.items()):
            arr = np.asarray(p) * 100.0
            ax.plot(
                arr[:, i],
                arr[:, j],
                styles[k % len(styles)],
                color=COLORS[k % len(COLORS)],
                lw=2.2 if k == 0 else 1.5,
                label=label,
            )
            ax.plot(arr[0, i], arr[0, j], "o", color=COLORS[k % len(COLORS)], ms=4)
        ax.set_xlabel(xl)
        ax.set_ylabel(yl)
        ax.set_aspect("equal", adjustable="datalim")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8, loc="best")
    fig.suptitle(title)
    return _png(fig)


def force_corridor(
    t: ArrayLike,
    force: ArrayLike,
    lower: ArrayLike,
    upper: ArrayLike,
    reversing: ArrayLike,
    progress: ArrayLike,
    mean: ArrayLike | None = None,
    title: str = "Interaction force vs GMR corridor",
) -> bytes:
    """|f| against the ±kσ corridor with reversal spans shaded, and the exercise progress."""
    plt = _plt()
    tt = np.asarray(t)
    fig, (ax, ax2) = plt.subplots(
        2, 1, figsize=(11, 6), sharex=True, gridspec_kw={"height_ratios": [2, 1]}
    )
    ax.fill_between(
        tt,
        np.asarray(lower),
        np.asarray(upper),
        color="#9ecae1",
        alpha=0.5,
        label="GMR corridor (±5σ)",
    )
    if mean is not None:
        ax.plot(tt, np.asarray(mean), color="#3182bd", lw=1, label="GMR mean")
    ax.plot(tt, np.asarray(force), color="k", lw=1.1, label="|f| measured")
    rev = np.asarray(reversing, dtype=bool)
    shade(ax, tt, rev, label="reversal")
    shade(ax2, tt, rev)
    ax.set_ylabel("force [N]")
    ax.legend(fontsize=8, loc="upper left")
    ax.grid(alpha=0.3)
    ax2.plot(tt, 100.0 * np.asarray(progress), color=COLORS[2])
    ax2.set_ylabel("progress [%]")
    ax2.set_xlabel("time [s]")
    ax2.grid(alpha=0.3)
    fig.suptitle(title)
    return _png(fig)


def tunnel(
    t: ArrayLike,
    deviation_m: Mapping[str, ArrayLike],
    f_o: ArrayLike,
    title: str = "Virtual tunnel",
) -> bytes:
    """Orthogonal force and the deviation from the reference path [cm] for one or more runs."""
    plt = _plt()
    tt = np.asarray(t)
    fig, (ax, ax2) = plt.subplots(2, 1, figsize=(11, 5.5), sharex=True)
    ax.plot(tt, np.asarray(f_o), color=COLORS[1], lw=1)
    ax.set_ylabel("|f_o| [N]")
    ax.grid(alpha=0.3)
    for k, (label, d) in enumerate(deviation_m.items()):
        arr = np.asarray(d)
        ax2.plot(np.asarray(tt)[: len(arr)], 100.0 * arr, color=COLORS[k], label=label)
    ax2.set_ylabel("deviation [cm]")
    ax2.set_xlabel("time [s]")
    ax2.legend(fontsize=8)
    ax2.grid(alpha=0.3)
    fig.suptitle(title)
    return _png(fig)


def progress_effort(
    runs: Mapping[str, tuple[ArrayLike, ArrayLike, ArrayLike]], title: str = "Effort-based dilation"
) -> bytes:
    """For each mode: (t, progress, f_t) — progress [%] and tangential effort [N] against time."""
    plt = _plt()
    n = len(runs)
    fig, axes = plt.subplots(1, n, figsize=(5.5 * n, 4), squeeze=False)
    for ax, (label, (t, prog, ft)) in zip(axes[0], runs.items()):
        ax.plot(np.asarray(t), 100.0 * np.asarray(prog), color=COLORS[2], label="progress")
        ax.set_ylabel("progress [%]", color=COLORS[2])
        ax.set_xlabel("time [s]")
        ax.set_ylim(-2, 102)
        ax.grid(alpha=0.3)
        ax2 = ax.twinx()
        ax2.plot(np.asarray(t), np.asarray(ft), color=COLORS[0], lw=0.9, alpha=0.8, label="f_t")
        ax2.set_ylabel("tangential effort f_t [N]", color=COLORS[0])
        ax.set_title(label)
    fig.suptitle(title)
    fig.tight_layout()
    return _png(fig)


def joint_angles(
    series: Mapping[str, tuple[ArrayLike, ArrayLike]],
    rom: Mapping[str, tuple[float, float]] | None = None,
    ylabel: str = "angle [deg]",
    title: str = "Main joint angle",
) -> bytes:
    """Joint angle series (normalised time [0, 1], angle [deg]) with optional ROM bands."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(9, 4))
    for k, (label, (x, y)) in enumerate(series.items()):
        ax.plot(np.asarray(x), np.asarray(y), color=COLORS[k % len(COLORS)], label=label, lw=1.6)
        if rom and label in rom:
            lo, hi = rom[label]
            ax.axhline(lo, color=COLORS[k % len(COLORS)], ls=":", lw=1)
            ax.axhline(hi, color=COLORS[k % len(COLORS)], ls=":", lw=1)
    ax.set_xlabel("normalised time")
    ax.set_ylabel(ylabel)
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    ax.set_title(title)
    return _png(fig)


def bars(
    labels: Sequence[str],
    values: Sequence[float],
    reference: Sequence[float] | None = None,
    ylabel: str = "",
    title: str = "",
) -> bytes:
    plt = _plt()
    fig, ax = plt.subplots(figsize=(7, 3.8))
    x = np.arange(len(labels))
    w = 0.38 if reference is not None else 0.6
    ax.bar(
        x - (w / 2 if reference is not None else 0),
        values,
        w,
        label="rehab-lfd (simulation)",
        color=COLORS[0],
    )
    if reference is not None:
        ax.bar(x + w / 2, reference, w, label="paper", color="#bbbbbb")
        ax.legend(fontsize=8)
    ax.set_xticks(x, labels)
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.grid(alpha=0.3, axis="y")
    return _png(fig)


def gmr_corridor(
    phases: ArrayLike,
    forces: ArrayLike,
    s_grid: ArrayLike,
    mean: ArrayLike,
    sigma: ArrayLike,
    k: float = 5.0,
    title: str = "GMR force model (calibration)",
    xlabel: str = "progress (share of the demonstration's time)",
) -> bytes:
    """Calibration samples |f| with the GMR mean and the ±kσ corridor (paper Fig. 4 left), against
    whatever ``phases``/``s_grid`` hold (the caller maps phases to progress)."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(9, 4))
    ax.plot(
        np.asarray(phases),
        np.asarray(forces),
        ".",
        ms=2,
        color="#777777",
        alpha=0.5,
        label="calibration samples",
    )
    sg, m, sd = np.asarray(s_grid), np.asarray(mean), np.asarray(sigma)
    ax.fill_between(
        sg, m - k * sd, m + k * sd, color="#f4a6a6", alpha=0.45, label=f"corridor ±{k:g}σ"
    )
    ax.plot(sg, m, color=COLORS[1], lw=1.8, label="GMR mean")
    ax.set_xlabel(xlabel)
    ax.set_ylabel("|f| [N]")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    ax.set_title(title)
    return _png(fig)
