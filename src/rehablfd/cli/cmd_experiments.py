"""``rehab experiments --out DIR [--quick] [--only N ...]``: the paper's eight experiments."""

from __future__ import annotations

import argparse

from rehablfd.cli import _args

HELP = (
    "Reproduce the paper's eight experiments (section IV) in simulation: reproduction error, "
    "body-frame invariance, scaling, ROM, virtual tunnel, effort-based dilation, reversal, "
    "passivity; writes DIR/summary.md, DIR/results.json and the figures."
)


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--out", type=_args.path, required=True, help="output directory")
    _args.add_force_option(p)
    p.add_argument(
        "--quick", action="store_true", help="fewer cases, faster passive pace (about a minute)"
    )
    p.add_argument(
        "--only",
        type=int,
        nargs="+",
        metavar="N",
        default=None,
        help="run only these (1..8; default all)",
    )
    p.add_argument(
        "--seed",
        type=_args.seed,
        default=0,
        help="seed of the patients and the sensor noise, an integer >= 0 (default 0)",
    )


def run(args: argparse.Namespace) -> int:
    import sys

    from rehablfd.experiments.suite import comparison_rows, run_experiments

    _args.claim_out_dir(args.out, args.force)
    results = run_experiments(
        args.out,
        quick=args.quick,
        only=args.only,
        seed=args.seed,
        progress=lambda msg: print(msg, file=sys.stderr, flush=True),
    )
    for r in comparison_rows(results):
        v = r["measured"]
        val = "-" if v is None else (f"{v:.3g}" if isinstance(v, float) else str(v))
        met = {True: "ok", False: "MISSED", None: ""}[r["met"]]
        paper = "-" if r["paper"] is None else f"{r['paper']:g}"
        print(f"{r['experiment']}  {r['label']}: {val} (paper {paper}) {met}")
    print(
        f"wrote {args.out}/summary.md, {args.out}/results.json and "
        f"{sum(len(x.figures) for x in results.values())} figures"
    )
    return 0
