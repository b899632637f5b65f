"""The full fault matrix (docs/reliability.md, "Fault matrix"): every exercise of the library ×
the three modes × the eight scenarios and the six F/T faults, each against its expected outcome,
and the invariants "0 unsafe samples" and "no timeout".

    MUJOCO_GL=egl nice -n 10 .venv/bin/python scripts/fault_matrix.py --json matrix.jsonl
    MUJOCO_GL=egl .venv/bin/python scripts/fault_matrix.py --quick            # CI's subset

Prints one line per case and the counts; exit 1 if any case failed its expectation or an
invariant (a row that cannot be calibrated is counted as refused, with its reason).
"""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import asdict

from rehablfd.errors import ParameterError
from rehablfd.experiments.fault_matrix import (
    MODES,
    Case,
    CaseResult,
    MatrixRunner,
    all_cases,
    counts,
    quick_cases,
)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument(
        "--quick",
        action="store_true",
        help="CI's subset (every exercise, mode, scenario and fault once)",
    )
    p.add_argument(
        "--full-config",
        action="store_true",
        help="calibrate on two repetitions and run passive at alpha 0.5 (default: the quick configuration)",
    )
    p.add_argument("--exercises", nargs="*", default=None, help="only these exercises")
    p.add_argument("--modes", nargs="*", default=None, choices=MODES, help="only these modes")
    p.add_argument(
        "--k-restore",
        type=float,
        default=5.0,
        help="restoring stiffness [1/s] (default 5, the demo's)",
    )
    p.add_argument("--json", default=None, help="append one JSON line per case to this file")
    args = p.parse_args(argv)

    cases = quick_cases() if args.quick else all_cases()
    if args.exercises:
        cases = [c for c in cases if c.exercise in args.exercises]
    if args.modes:
        cases = [c for c in cases if c.mode in args.modes]
    runner = MatrixRunner(quick=not args.full_config, k_restore=args.k_restore)
    results: list[CaseResult] = []
    refused: list[tuple[Case, str]] = []
    for case in cases:
        try:
            r = runner.run(case)
        except ParameterError as exc:
            refused.append((case, str(exc)))
            print(f"REFUSED {case}: {exc}", flush=True)
            continue
        results.append(r)
        mark = "ok  " if r.ok else "FAIL"
        print(
            f"{mark} {case}: {r.outcome} ({r.halt_reason or '-'}), {r.reversals} rev, peak {r.peak_force_n:.1f} N, "
            f"{r.duration_s:.1f} s sim / {r.wall_s:.1f} s; expected {r.expected}"
            + (f"; {'; '.join(r.problems)}" if r.problems else ""),
            flush=True,
        )
        if args.json:
            with open(args.json, "a") as fh:
                row = {**asdict(r), "case": str(case), "ok": r.ok}
                fh.write(json.dumps(row, default=str) + "\n")
    c = counts(results, refused)
    print(json.dumps(c, indent=1))
    return 0 if not c["failed"] and c["unsafe_samples"] == 0 else 1


if __name__ == "__main__":
    sys.exit(main())
