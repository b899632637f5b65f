"""``rehab bench SUITE``: measure speed against a peer library in the same run."""

from __future__ import annotations

import argparse
import importlib
import json
import sys

from rehablfd.bench import SUITES
from rehablfd.cli import _args
from rehablfd.errors import MissingDependencyError, RehabError

HELP = (
    "Measure speed: 'learning' (DMP fit, corridor query vs movement_primitives and gmr), "
    "'control' (the 500 Hz step), 'sim' (real-time factor), 'perception' (frames per second), "
    "'robot' (the 500 Hz loop through the real ur_rtde against the controller emulator)."
)


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("suite", choices=SUITES, help="which benchmark to run")
    p.add_argument("--json", action="store_true", help="print one JSON object instead of a table")
    p.add_argument("--quick", action="store_true", help="fewer repetitions (smoke test)")
    p.add_argument(
        "--out", type=_args.path, help="also write the figures to this JSON file (default: none)"
    )
    _args.add_force_option(p)


def run(args: argparse.Namespace) -> int:
    if args.out:
        _args.claim_out_files((args.out,), args.force)  # before the benchmark, not after
    try:
        module = importlib.import_module(f"rehablfd.bench.{args.suite}")
    except ModuleNotFoundError as exc:
        if exc.name == f"rehablfd.bench.{args.suite}":
            raise RehabError(f"benchmark '{args.suite}' is not available in this version") from exc
        raise MissingDependencyError(
            f"benchmark '{args.suite}' needs the missing package '{exc.name}': "
            "install the dev extra (pip install -e '.[all,dev]')"
        ) from exc
    from rehablfd.cli.native_logs import filtered_stderr

    with filtered_stderr():
        figures = module.run(quick=args.quick)
    text = json.dumps(figures, indent=None if args.json else 2, sort_keys=False)
    if args.out:
        try:
            args.out.write_text(json.dumps(figures, indent=2) + "\n")
        except OSError as exc:
            raise RehabError(f"--out {args.out}: cannot write ({exc.strerror})") from None
    if args.json:
        print(text)
    else:
        width = max((len(k) for k in figures), default=0)
        for key, value in figures.items():
            shown = f"{value:.4g}" if isinstance(value, float) else value
            print(f"{key:<{width}}  {shown}")
    sys.stdout.flush()
    return 0
