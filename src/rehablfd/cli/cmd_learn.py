"""``rehab learn DEMO.csv --limb-length L --out EXERCISE.json``: learn an exercise from a demo."""

from __future__ import annotations

import argparse
from pathlib import Path

from rehablfd.cli import _args

HELP = (
    "Learn an exercise (Cartesian DMP, normalised by the demonstrator's limb length) from a "
    "trajectory CSV (t,x,y,z,qw,qx,qy,qz; body frame) and write the exercise JSON."
)


#: a wrist farther from the shoulder than this share of the limb length is warned about: the arm
#: cannot reach it (the path is scaled with L, so the share is the patient's too)
REACH_WARN = 1.0


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "demo", type=Path, help="demonstration trajectory CSV (header t,x,y,z,qw,qx,qy,qz)"
    )
    p.add_argument(
        "--limb-length",
        type=float,
        required=True,
        metavar="L",
        help="the demonstrator's shoulder-to-wrist length [m], 0.1..2 (required)",
    )
    p.add_argument("--out", type=_args.path, required=True, help="exercise JSON to write")
    _args.add_force_option(p)
    p.add_argument(
        "--basis",
        type=int,
        default=None,
        metavar="N",
        help="Gaussian basis functions per degree of freedom (default 50)",
    )
    p.add_argument("--name", default=None, help="exercise name (default: the CSV's file name)")


def run(args: argparse.Namespace) -> int:
    import math

    import numpy as np

    from rehablfd.errors import ParameterError
    from rehablfd.geometry import quaternion as quat
    from rehablfd.learning.dmp import CartesianDMP, DmpParams
    from rehablfd.learning.exercise import Exercise, save_exercise
    from rehablfd.learning.plausibility import check_demonstration, check_dmp
    from rehablfd.learning.trajectory import read_trajectory_csv

    demo = read_trajectory_csv(args.demo)
    _args.claim_out_files((args.out,), args.force, inputs=(args.demo,))
    reach = float(np.max(np.linalg.norm(demo.positions, axis=1)))
    limb = args.limb_length
    if math.isfinite(limb) and limb > 0 and reach > 2.0 * limb:
        # the body frame is anchored at the shoulder: the wrist stays within about one limb length
        raise ParameterError(
            f"{args.demo}: the wrist goes {reach:.3g} m from the shoulder, more than twice --limb-length "
            f"{limb:g} m; is the file in metres and in the body frame (header t,x,y,z,qw,qx,qy,qz)?"
        )
    if math.isfinite(limb) and limb > 0 and reach > REACH_WARN * limb:
        print(
            f"warning: the wrist goes {reach:.3f} m from the shoulder, {100 * reach / limb:.1f} % of --limb-length "
            f"{limb:g} m, farther than a straight arm reaches: scaled to a patient, the path pulls the arm straight "
            "there (the 50 N halt may stop it); check the limb length (DEMO.json's limb_length_m) or re-record"
        )
    try:
        check_demonstration(demo)
    except ParameterError as exc:
        raise ParameterError(f"{args.demo}: {exc}") from None
    params = DmpParams() if args.basis is None else DmpParams(n_basis=args.basis)
    dmp = CartesianDMP.fit(demo, args.limb_length, params)
    try:
        check_dmp(dmp)  # what every loader of the file checks: learn writes no file they refuse
    except ParameterError as exc:
        raise ParameterError(f"{args.demo}: the learned exercise: {exc}") from None
    name = args.name if args.name is not None else args.demo.stem
    save_exercise(args.out, Exercise(name, dmp, str(args.demo)))
    out = dmp.rollout(args.limb_length)
    # the rollout is on a uniform grid; compare at the demo's own times
    pos = np.column_stack(
        [np.interp(demo.times - demo.times[0], out.times, out.positions[:, i]) for i in range(3)]
    )
    pos_rms_mm = 1e3 * float(np.sqrt(np.mean(np.sum((pos - demo.positions) ** 2, axis=1))))
    ang = (
        quat.angle_between(out.quaternions, demo.quaternions)
        if out.n_samples == demo.n_samples
        else None
    )
    ang_txt = "" if ang is None else f", {np.degrees(np.sqrt(np.mean(ang**2))):.3f} deg RMS"
    print(
        f"learned '{name}': {demo.n_samples} poses over {dmp.tau:.2f} s, {params.n_basis} basis functions; "
        f"reproduction {pos_rms_mm:.3f} mm RMS{ang_txt}; reach ratio R = "
        f"{demo.path_length() / args.limb_length:.3f}"
    )
    print(f"wrote {args.out}")
    return 0
