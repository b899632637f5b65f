"""``rehab rollout EXERCISE.json --limb-length L --out PATH.csv``: reproduce a learned exercise."""

from __future__ import annotations

import argparse
from pathlib import Path

from rehablfd.cli import _args

HELP = (
    "Reproduce a learned exercise at the demonstration's timing, scaled to a limb length, and "
    "write it as a trajectory CSV (t,x,y,z,qw,qx,qy,qz; body frame)."
)


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("exercise", type=Path, help="exercise JSON written by 'rehab learn'")
    p.add_argument(
        "--limb-length",
        type=float,
        required=True,
        metavar="L",
        help="the patient's shoulder-to-wrist length [m], 0.1..2 (required)",
    )
    p.add_argument("--out", type=_args.path, required=True, help="trajectory CSV to write")
    _args.add_force_option(p)
    p.add_argument(
        "--dt",
        type=float,
        default=None,
        help="time step [s], in (0, the exercise's duration] (default: the demonstration's mean step)",
    )


def run(args: argparse.Namespace) -> int:
    from rehablfd.learning.exercise import load_exercise
    from rehablfd.learning.trajectory import write_trajectory_csv

    ex = load_exercise(args.exercise)
    _args.claim_out_files((args.out,), args.force, inputs=(args.exercise,))
    traj = ex.dmp.rollout(args.limb_length, dt=args.dt)
    write_trajectory_csv(args.out, traj)
    print(
        f"'{ex.name}' for L = {args.limb_length:.3f} m: {traj.n_samples} poses over {traj.duration:.2f} s, "
        f"path {traj.path_length():.3f} m, reach ratio R = {traj.path_length() / args.limb_length:.3f}"
    )
    print(f"wrote {args.out}")
    return 0
