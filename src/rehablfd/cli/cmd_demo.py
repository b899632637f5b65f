"""``rehab demo --out DIR``: the whole system, from a therapist's RGB-D video to a report."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from rehablfd.cli import _args

HELP = (
    "Run the whole system on this machine: render a therapist's RGB-D demonstration, perceive it, learn the DMP, "
    "calibrate a simulated patient's force corridor, run passive/assisted/resistive sessions (with sudden resistive forces and "
    "orthogonal pushes) on the simulated UR5e, and write DIR/report.html and DIR/summary.json."
)


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--out",
        type=_args.path,
        default=Path("demo-out"),
        help="output directory (default: demo-out)",
    )
    _args.add_force_option(p)
    p.add_argument(
        "--exercise",
        default="shoulder_rotation",
        choices=("elbow_flexion", "shoulder_abduction", "shoulder_rotation"),
        help="the exercise the therapist demonstrates (default: shoulder_rotation)",
    )
    p.add_argument(
        "--patient-limb-length",
        type=float,
        default=0.53,
        help="simulated patient's shoulder→wrist length [m], 0.3..0.9 (default 0.53)",
    )
    p.add_argument(
        "--patient-trunk-yaw-deg",
        type=float,
        default=15.0,
        help="simulated patient's trunk rotation [deg], within +-90 (default +15)",
    )
    p.add_argument(
        "--backend",
        default="mediapipe",
        choices=("mediapipe", "yolo"),
        help="body keypoint detector (default mediapipe)",
    )
    p.add_argument("--db", type=_args.path, help="session database (default: DIR/sessions.sqlite3)")
    p.add_argument(
        "--quick", action="store_true", help="shorter clip and fewer sessions (a smoke test)"
    )
    p.add_argument(
        "--seed",
        type=_args.seed,
        default=0,
        help="seed of the depth noise, sensor noise and patient behaviour, an integer >= 0 (default 0)",
    )


def run(args: argparse.Namespace) -> int:
    import os

    os.environ.setdefault("MUJOCO_GL", "egl")
    from rehablfd.demo import DemoConfig, run_demo

    config = DemoConfig(
        exercise=args.exercise,
        patient_limb_length=args.patient_limb_length,
        patient_trunk_yaw_deg=args.patient_trunk_yaw_deg,
        backend=args.backend,
        quick=args.quick,
        seed=args.seed,
    )
    # the session database keeps the earlier runs' sessions (README); everything else is replaced
    _args.claim_out_dir(args.out, args.force, keep=(args.db or args.out / "sessions.sqlite3",))

    def progress(msg: str) -> None:
        print(msg, flush=True)

    from rehablfd.cli.native_logs import filtered_stderr

    with filtered_stderr():
        run_demo(args.out, config=config, db=args.db, progress=progress)
    sys.stdout.flush()
    return 0
