"""Files of a simulated session: ``summary.json``, ``log.csv``, ``ground_truth.csv`` and figures.

The figures only draw (:mod:`rehablfd.report.plots`); every number comes from the session.
"""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from rehablfd.errors import InputFileError
from rehablfd.experiments.session import SimulatedSession
from rehablfd.runtime.log import LOG_COLUMNS


def _clean(value: Any) -> Any:
    """JSON-ready copy: NaN/inf → None, numpy scalars → Python."""
    if isinstance(value, dict):
        return {k: _clean(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_clean(v) for v in value]
    if isinstance(value, (np.floating, float)):
        v = float(value)
        return v if math.isfinite(v) else None
    if isinstance(value, np.integer):
        return int(value)
    if isinstance(value, np.bool_):
        return bool(value)
    return value


def write_json(path: Path, doc: Any) -> None:
    """Write ``doc`` as indented JSON (NaN written as null)."""
    path.write_text(json.dumps(_clean(doc), indent=2) + "\n")


def write_log_csv(path: Path, log: dict[str, np.ndarray]) -> None:
    """The 500 Hz log with the :data:`LOG_COLUMNS` header."""
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(LOG_COLUMNS)
        cols = [np.asarray(log[c]) for c in LOG_COLUMNS]
        for row in zip(*cols):
            w.writerow([f"{v:.6g}" for v in row])


def write_ground_truth_csv(path: Path, gt: dict[str, np.ndarray]) -> None:
    """The 50 Hz ground truth: time, true wrist and TCP in the true body frame, joint angles."""
    names = [k for k in gt if k not in ("wrist_body", "tcp_body")]
    header = ["t", "wrist_x", "wrist_y", "wrist_z", "tcp_x", "tcp_y", "tcp_z"] + [
        (f"{n}_deg" if n not in ("t", "progress", "repetition") else n) for n in names if n != "t"
    ]
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(header)
        cols = [gt["t"], *gt["wrist_body"].T, *gt["tcp_body"].T] + [
            gt[n] for n in names if n != "t"
        ]
        for row in zip(*cols):
            w.writerow([f"{v:.6g}" for v in row])


def session_figures(session: SimulatedSession) -> dict[str, bytes]:
    """PNG figures of one session: paths, force vs corridor with progress, effort, joint angle."""
    from rehablfd.report import plots

    log, gt, sm = session.result.log, session.ground_truth, session.summary
    figs: dict[str, bytes] = {}
    figs["paths.png"] = plots.paths_3views(
        {"reference (scaled)": session.path.positions, "executed wrist (true)": gt["wrist_body"]},
        title=f"{sm['exercise']}: wrist path in the body frame ({sm['mode']}, {sm['scenario']})",
    )
    t = log["t"] - log["t"][0] if log["t"].size else log["t"]
    lo = np.where(np.isfinite(log["corridor_lo"]), log["corridor_lo"], np.nan)
    hi = np.where(np.isfinite(log["corridor_hi"]), log["corridor_hi"], np.nan)
    figs["force.png"] = plots.force_corridor(
        t,
        log["f_norm"],
        lo,
        hi,
        log["state"] == 1.0,
        log["progress"],
        title=f"|f| vs corridor, reversals shaded ({sm['scenario']})",
    )
    figs["effort.png"] = plots.progress_effort(
        {sm["mode"]: (t, log["progress"], log["f_t"])}, title="Progress and tangential effort"
    )
    joint = sm.get("main_joint")
    if joint and joint in gt and gt["t"].size > 1:
        x = (gt["t"] - gt["t"][0]) / max(gt["t"][-1] - gt["t"][0], 1e-9)
        figs["joint.png"] = plots.joint_angles(
            {f"{joint} (patient)": (x, gt[joint])},
            title=f"{joint}: ROM {sm['rom_deg']:.1f} deg "
            f"(demonstration {sm['rom_demo_deg']:.1f} deg)",
        )
    return figs


def write_session_outputs(
    session: SimulatedSession, out_dir: str | Path, plots: bool = True
) -> list[Path]:
    """Write ``summary.json``, ``log.csv``, ``ground_truth.csv`` and (``plots``) the PNG figures
    into ``out_dir`` (created). Returns the paths written."""
    out = Path(out_dir)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputFileError(
            f"{out}: cannot create the output directory ({exc.strerror})"
        ) from None
    written = [out / "summary.json", out / "log.csv", out / "ground_truth.csv"]
    write_json(written[0], session.summary)
    write_log_csv(written[1], session.result.log)
    write_ground_truth_csv(written[2], session.ground_truth)
    if plots:
        for name, png in session_figures(session).items():
            (out / name).write_bytes(png)
            written.append(out / name)
    return written
