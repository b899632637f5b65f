"""Every library exercise on the simulated patient (docs/experiments.md, "Library sessions").

Each exercise's clean motion-capture wrist path (``library.wrist_path``, 6 s, 50 Hz, one
repetition, at the demonstrator's limb length) is learned with ``rehab learn`` and run with
``rehab simulate --scenario nominal --strap auto --calibration none`` (no corridor) in the passive
and assisted modes on patients of the demonstrator's size and of ``--other`` m, and prints one
markdown table row per session:

    MUJOCO_GL=egl nice -n 10 .venv/bin/python scripts/library_sessions.py [--only NAME ...] [--json rows.jsonl]
        [--placement auto]

The same straps on another tree (the hinge-chain baseline): ``--dump-straps straps.json`` here,
then ``--straps-from straps.json`` there.

The ROM columns are the main angle's excursion (max - min) [deg] over the session's ground truth
(the ball shoulder's angles in the arm model) against the excursion of the library's key poses.
"""

from __future__ import annotations

import argparse
import contextlib
import csv
import io
import json
import math
import tempfile
from pathlib import Path

import numpy as np

from rehablfd.cli.main import main as rehab
from rehablfd.errors import ParameterError
from rehablfd.learning.trajectory import Trajectory, write_trajectory_csv
from rehablfd.patients import library
from rehablfd.patients.library import POSE_FIELDS

DEMONSTRATOR_M = 0.57
MODES = ("passive", "assisted")
#: the library's main angle -> its column in a session's ground_truth.csv and its key-pose field
COLUMNS = {
    "elbow_flexion": ("elbow_flexion_deg", "elbow_flexion"),
    "axial_rotation": ("axial_rotation_deg", "axial_rotation"),
    "elevation": ("elevation_deg", "elevation"),
    "plane_of_elevation": ("plane_of_elevation_deg", "plane"),
}


def demonstrated_excursion(name: str) -> float:
    """The main angle's excursion over the library's key poses [deg]."""
    ex = library.exercise(name)
    k = POSE_FIELDS.index(COLUMNS[ex.main_angle][1])
    values = [p.as_array()[k] for p in ex.keyposes]
    return float(max(values) - min(values))


def reached_excursion(ground_truth: Path, column: str) -> float:
    with ground_truth.open() as fh:
        rows = list(csv.DictReader(fh))
    if not rows or column not in rows[0]:  # a tree whose ground truth lacks the arm model's angles
        return math.nan
    v = np.array([float(r[column]) if r[column] not in ("", "nan") else math.nan for r in rows])
    v = v[np.isfinite(v)]
    return float(v.max() - v.min()) if len(v) else math.nan


def learn(name: str, work: Path) -> Path:
    t, p, q = library.wrist_path(name, DEMONSTRATOR_M, duration_s=6.0, fps=50.0)
    csv_path, json_path = work / f"{name}.csv", work / f"{name}.json"
    write_trajectory_csv(csv_path, Trajectory(times=t, positions=p, quaternions=q))
    with contextlib.redirect_stdout(io.StringIO()):
        if (
            rehab(
                [
                    "learn",
                    str(csv_path),
                    "--limb-length",
                    str(DEMONSTRATOR_M),
                    "--out",
                    str(json_path),
                ]
            )
            != 0
        ):
            raise RuntimeError(f"rehab learn failed for {name}")
    return json_path


def strap_args(
    name: str, limb: float, given: dict[str, dict[str, float | None]] | None
) -> list[str]:
    """``--strap auto``, or the straps written by ``--dump-straps`` (for a tree without it)."""
    if given is None:
        return ["--strap", "auto"]
    out: list[str] = []
    for joint, angle in given[f"{name}@{limb:.2f}"].items():
        out += ["--strap", joint if angle is None else f"{joint}={angle:.2f}"]
    return out


def session(
    name: str,
    exercise: Path,
    mode: str,
    limb: float,
    work: Path,
    straps: dict[str, dict[str, float | None]] | None = None,
    placement: str = "fixed",
) -> dict[str, object]:
    out = work / f"{name}_{mode}_{limb:.2f}"
    row: dict[str, object] = {"exercise": name, "mode": mode, "limb_m": limb}
    args = [
        "simulate",
        str(exercise),
        "--mode",
        mode,
        "--scenario",
        "nominal",
        "--limb-length",
        str(limb),
        *strap_args(name, limb, straps),
        "--calibration",
        "none",
        "--no-plots",
        "--out",
        str(out),
        "--force",
    ]
    if placement != "fixed":  # a tree without --placement takes the fixed one
        args += ["--placement", placement]
    try:
        with contextlib.redirect_stdout(io.StringIO()):
            rc = rehab(args)
    except ParameterError as exc:
        row.update(outcome=f"refused: {exc}")
        return row
    if rc != 0:
        row.update(outcome=f"exit {rc}")
        return row
    sm = json.loads((out / "summary.json").read_text())
    main_angle = library.exercise(name).main_angle
    if "robot_base_from_seat_m" in sm:
        row.update(
            base_from_seat_m=sm["robot_base_from_seat_m"],
            placement_margin_mm=sm.get("placement_margin_mm"),
        )
    row.update(
        outcome=sm["outcome"] + (f" ({sm['halt_reason']})" if sm.get("halt_reason") else ""),
        peak_force_n=sm["peak_force_n"],
        rmse_cm=100.0 * (sm["reproduction_rmse_m"] or math.nan),
        main_angle=main_angle,
        rom_deg=reached_excursion(out / "ground_truth.csv", COLUMNS[main_angle][0]),
        rom_demo_deg=demonstrated_excursion(name),
        duration_s=sm["duration_s"],
    )
    return row


def table_row(r: dict[str, object]) -> str:
    if "peak_force_n" not in r:
        return f"| {r['exercise']} | {r['mode']} | {r['limb_m']:.2f} | {r['outcome']} | | | | |"
    return (
        f"| {r['exercise']} | {r['mode']} | {r['limb_m']:.2f} | {r['outcome']} | {r['peak_force_n']:.1f} | "
        f"{r['rmse_cm']:.2f} | {r['main_angle']} {r['rom_deg']:.1f} / {r['rom_demo_deg']:.1f} | "
        f"{r['duration_s']:.1f} |"
    )


def main() -> int:
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument(
        "--only", nargs="*", default=None, help="exercise names (default: the whole library)"
    )
    ap.add_argument(
        "--other",
        type=float,
        default=0.52,
        help="the second patient's limb length [m] (default 0.52)",
    )
    ap.add_argument("--modes", nargs="*", default=list(MODES))
    ap.add_argument(
        "--placement",
        choices=("fixed", "auto"),
        default="fixed",
        help="where the robot stands ('rehab simulate --placement'; default fixed)",
    )
    ap.add_argument(
        "--json", type=Path, default=None, help="also append each row to this JSON-lines file"
    )
    ap.add_argument(
        "--limbs",
        nargs="*",
        type=float,
        default=None,
        help="limb lengths [m] (default: 0.57 and --other)",
    )
    ap.add_argument(
        "--dump-straps",
        type=Path,
        default=None,
        help="write the straps --strap auto derives per exercise and limb length to this JSON and stop",
    )
    ap.add_argument(
        "--straps-from",
        type=Path,
        default=None,
        help="give the straps of this JSON explicitly instead of --strap auto (a tree without it)",
    )
    args = ap.parse_args()
    names = args.only or list(library.NAMES)
    limbs = args.limbs or [DEMONSTRATOR_M, args.other]
    if args.dump_straps is not None:
        from rehablfd.experiments.straps import strap_holds
        from rehablfd.learning.exercise import load_exercise

        table: dict[str, dict[str, float | None]] = {}
        with tempfile.TemporaryDirectory() as tmp:
            for name in names:
                ex = load_exercise(learn(name, Path(tmp)))
                for limb in limbs:
                    path = ex.dmp.reference_path(limb)
                    table[f"{name}@{limb:.2f}"] = strap_holds(
                        path.positions, path.quaternions, limb
                    )
        args.dump_straps.write_text(json.dumps(table, indent=1))
        return 0
    straps = json.loads(args.straps_from.read_text()) if args.straps_from is not None else None
    print(
        "| exercise | mode | limb [m] | outcome | peak force [N] | wrist RMS off path [cm] | main angle ROM reached / "
        "demonstrated [deg] | duration [s] |"
    )
    print("|---|---|---|---|---|---|---|---|")
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        for name in names:
            exercise = learn(name, work)
            for limb in limbs:
                for mode in args.modes:
                    r = session(name, exercise, mode, limb, work, straps, args.placement)
                    print(table_row(r), flush=True)
                    if args.json is not None:
                        with args.json.open("a") as fh:
                            fh.write(json.dumps(r) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
