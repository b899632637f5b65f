"""``rehab calibrate EXERCISE.json --mode M --limb-length L --out MODEL.json``: the GMR corridor."""

from __future__ import annotations

import argparse
from pathlib import Path

from rehablfd.cli import _args

HELP = (
    "Learn the patient's force corridor (GMM/GMR over the phase, paper III-C-3) on the simulated "
    "patient: passive mode guides the relaxed limb, active modes let the patient's effort drive "
    "the phase; writes the force-model JSON and a figure of the samples and the +-k sigma corridor."
)


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("exercise", type=Path, help="exercise JSON (rehab learn)")
    p.add_argument(
        "--mode", default="passive", help="passive | assisted | resistive (default passive)"
    )
    _args.add_simulated_patient_options(p)
    p.add_argument(
        "--out",
        type=_args.path,
        required=True,
        help="force-model JSON to write (and MODEL.png beside it)",
    )
    _args.add_force_option(p)
    p.add_argument(
        "--patient",
        type=_args.patient_id,
        default=None,
        metavar="ID",
        help="bind the model to this pseudonymous patient and this exercise file, the form "
        "'rehab run --calibration' requires",
    )
    p.add_argument(
        "--repetitions",
        type=_args.positive_int,
        default=3,
        help="guided repetitions, >= 1 (default 3)",
    )
    p.add_argument(
        "--seed",
        type=_args.seed,
        default=0,
        help="seed of the sensor noise, an integer >= 0 (default 0)",
    )
    _args.add_pace_options(p)
    p.add_argument(
        "--corridor-k",
        type=_args.positive_float,
        default=5.0,
        help="corridor half-width for the figure [sigma], > 0 (default 5)",
    )
    _args.add_strap_option(p)
    _args.add_placement_option(p)
    p.add_argument("--no-plot", action="store_true", help="skip the figure (MODEL.png)")


def run(args: argparse.Namespace) -> int:
    import numpy as np

    from rehablfd.errors import InputFileError
    from rehablfd.experiments.calibration import CalibrationConfig, calibrate, record_calibration
    from rehablfd.files import file_sha256
    from rehablfd.learning.exercise import load_exercise, save_calibration
    from rehablfd.learning.gmr_corridor import GmrCorridor
    from rehablfd.session.plan import corridor_from

    _args.claim_out_files(
        (args.out, args.out.with_suffix(".png")), args.force, inputs=(args.exercise,)
    )
    exercise = load_exercise(args.exercise)
    limb = args.limb_length if args.limb_length is not None else exercise.dmp.limb_length
    overrides: dict[str, object] = {}
    if args.alpha is not None:
        overrides["alpha"] = args.alpha
    if args.k_restore is not None:
        overrides["k_restore"] = args.k_restore
    config = CalibrationConfig(repetitions=args.repetitions)
    rec = record_calibration(
        exercise,
        mode=args.mode,
        limb_length=limb,
        trunk_yaw_deg=args.trunk_yaw_deg,
        seed=args.seed,
        config=config,
        joint_holds=_args.resolve_straps(_args.straps(args.strap), exercise, limb),
        placement=args.placement,
        **overrides,
    )
    model = calibrate(exercise, config=config, record=rec)
    # bound to this exercise file always (simulate and run check it), to the patient with --patient
    save_calibration(args.out, model, args.patient, file_sha256(args.exercise))
    corridor = corridor_from(model, args.corridor_k)
    assert isinstance(corridor, GmrCorridor)
    grid = np.linspace(corridor.s_min, corridor.s_max, 200)
    lo, hi = corridor.limits_many(grid)
    print(
        f"calibrated on {len(rec.phases)} samples from {args.repetitions} repetitions: {model.n_components} "
        f"components; corridor upper limit {np.min(hi):.1f}..{np.max(hi):.1f} N"
    )
    print(f"wrote {args.out}")
    if not args.no_plot:
        from rehablfd.experiments.plots import corridor_samples

        png = args.out.with_suffix(".png")
        figure = corridor_samples(
            rec.phases,
            rec.forces,
            grid,
            (lo + hi) / 2,
            lo,
            hi,
            title=f"{exercise.name}: GMR force corridor (+-{args.corridor_k:g} sigma)",
        )
        try:
            png.write_bytes(figure)
        except OSError as exc:
            raise InputFileError(
                f"{png}: cannot write the figure ({exc.strerror}); the model is in {args.out}"
            ) from None
        print(f"wrote {png}")
    return 0
