"""The paper's eight experiments (§IV) in simulation: one call, numbers, tables and figures.

>>> results = run_experiments("out/", quick=True, only=[1, 7])   # doctest: +SKIP

writes ``out/summary.md`` (the comparison table in Markdown), ``out/results.json`` (every metric,
table row and note) and the figures ``out/expN_*.png``. docs/experiments.md describes each
experiment, its protocol and its numbers.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any

from rehablfd.errors import ParameterError
from rehablfd.experiments import dynamics, spatial, sweep
from rehablfd.experiments.common import ExperimentResult, Runner, SuiteConfig
from rehablfd.experiments.outputs import write_json
from rehablfd.experiments.paper import TITLES, figures_for

EXPERIMENTS: dict[int, Callable[[Runner], ExperimentResult]] = {
    1: spatial.reproduction,
    2: spatial.invariance,
    3: spatial.scaling,
    4: spatial.range_of_motion,
    5: dynamics.tunnel,
    6: dynamics.dilation,
    7: dynamics.reversal,
    8: sweep.passivity_sweep,
}


def _selection(only: Iterable[int] | None) -> list[int]:
    if only is None:
        return sorted(EXPERIMENTS)
    chosen = sorted({int(n) for n in only})
    bad = [n for n in chosen if n not in EXPERIMENTS]
    if bad:
        raise ParameterError(f"experiments: unknown experiment number(s) {bad}; expected 1..8")
    return chosen


def comparison_rows(results: dict[int, ExperimentResult]) -> list[dict[str, Any]]:
    """One row per paper figure: experiment, label, paper, measured, goal, met."""
    rows = []
    for n, res in sorted(results.items()):
        for fig in figures_for(n):
            value = res.metrics.get(fig.key)
            rows.append(
                {
                    "experiment": n,
                    "title": res.title,
                    "key": fig.key,
                    "label": fig.label,
                    "paper": fig.paper,
                    "measured": value,
                    "goal": fig.goal,
                    "goal_kind": fig.goal_kind,
                    "met": fig.met(value),
                    "where": fig.where,
                }
            )
    return rows


def _fmt(v: Any) -> str:
    if v is None:
        return "–"
    if isinstance(v, bool):
        return "yes" if v else "**no**"
    if isinstance(v, float):
        return f"{v:.3g}" if abs(v) < 1000 else f"{v:.0f}"
    return str(v)


def markdown_summary(
    results: dict[int, ExperimentResult], config: SuiteConfig, wall_s: float
) -> str:
    """The summary table (and each experiment's notes) in Markdown."""
    lines = [
        "# rehab-lfd: the paper's experiments in simulation",
        "",
        (
            f"MuJoCo UR5e + simulated patient; {'quick' if config.quick else 'full'} run, seed {config.seed}, "
            f"passive alpha {config.alpha:g}, restoring stiffness {config.k_restore:g}/s where stated; "
            f"{wall_s:.0f} s wall-clock."
        ),
        "",
        "| # | experiment | figure | paper | simulation | goal | met |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in comparison_rows(results):
        goal = (
            "–"
            if r["goal"] is None
            else ("≤ " if r["goal_kind"] == "max" else "≥ ") + _fmt(r["goal"])
        )
        lines.append(
            f"| {r['experiment']} | {r['title']} | {r['label']} ({r['where']}) | {_fmt(r['paper'])} | "
            f"{_fmt(r['measured'])} | {goal} | {_fmt(r['met'])} |"
        )
    for n, res in sorted(results.items()):
        lines += ["", f"## {n}. {res.title}", ""]
        if res.table:
            keys = list(dict.fromkeys(k for row in res.table for k in row))
            lines += ["| " + " | ".join(keys) + " |", "|" + "---|" * len(keys)]
            lines += ["| " + " | ".join(_fmt(row.get(k)) for k in keys) + " |" for row in res.table]
        lines += [""] + [f"- {note}" for note in res.notes]
        lines += [f"- figure: `{name}`" for name in res.figures]
    return "\n".join(lines) + "\n"


def run_experiments(
    out_dir: str | Path | None = None,
    *,
    quick: bool = False,
    only: Iterable[int] | None = None,
    seed: int = 0,
    config: SuiteConfig | None = None,
    progress: Callable[[str], None] | None = None,
) -> dict[int, ExperimentResult]:
    """Run the selected experiments (all eight by default) and, with ``out_dir``, write
    ``summary.md``, ``results.json`` and the figures there.

    Parameters
    ----------
    out_dir : output directory (created), or None to write nothing.
    quick : fewer cases, passive mode at the demonstration's pace (tests).
    only : experiment numbers to run (1..8).
    seed : seed of the patients and the sensor noise.
    config : a full configuration instead of ``quick`` / ``seed``.
    progress : called with a one-line message before each experiment.
    """
    cfg = config if config is not None else SuiteConfig.make(quick=quick, seed=seed)
    chosen = _selection(only)
    runner = Runner(cfg)
    results: dict[int, ExperimentResult] = {}
    t0 = time.perf_counter()
    for n in chosen:
        if progress is not None:
            progress(f"experiment {n}: {TITLES[n]} ...")
        results[n] = EXPERIMENTS[n](runner)
    wall = time.perf_counter() - t0
    if out_dir is not None:
        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        for res in results.values():
            for name, png in res.figures.items():
                (out / name).write_bytes(png)
        write_json(
            out / "results.json",
            {
                "config": {
                    "quick": cfg.quick,
                    "seed": cfg.seed,
                    "alpha": cfg.alpha,
                    "k_restore": cfg.k_restore,
                    "demo_limb_length_m": cfg.demo_limb_length,
                },
                "wall_s": wall,
                "comparison": comparison_rows(results),
                "experiments": {
                    str(n): {
                        "title": r.title,
                        "metrics": r.metrics,
                        "table": r.table,
                        "notes": r.notes,
                        "figures": list(r.figures),
                    }
                    for n, r in results.items()
                },
            },
        )
        (out / "summary.md").write_text(markdown_summary(results, cfg, wall))
    return results
