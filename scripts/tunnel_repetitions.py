"""Tunnel deviation per repetition (docs/reliability.md, "Tunnel over repetitions").

One simulated session of N back-to-back repetitions of a library exercise with its protocol
straps; prints, per repetition, the controller's tunnel deviation ``‖p − p(s)‖`` at its first
sample, its largest and its last [cm].

    MUJOCO_GL=egl .venv/bin/python scripts/tunnel_repetitions.py shoulder_rotation passive 10 --k-restore 0
"""

from __future__ import annotations

import argparse

import numpy as np

from rehablfd.experiments.common import SuiteConfig
from rehablfd.experiments.session import simulate_session


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("exercise", choices=[s.name for s in SuiteConfig().exercises])
    p.add_argument("mode", choices=["passive", "assisted", "resistive"])
    p.add_argument("repetitions", type=int)
    p.add_argument(
        "--k-restore",
        type=float,
        default=0.0,
        help="restoring stiffness [1/s] (default 0, the paper's)",
    )
    p.add_argument("--scenario", default="nominal")
    args = p.parse_args(argv)
    spec = SuiteConfig().spec(args.exercise)
    kw = {"alpha": 1.0} if args.mode == "passive" else {}
    s = simulate_session(
        spec.exercise(0.61),
        mode=args.mode,
        scenario=args.scenario,
        repetitions=args.repetitions,
        k_restore=args.k_restore,
        joint_holds=dict(spec.holds) or None,
        **kw,
    )
    print(
        f"{args.exercise} / {args.mode} / {args.scenario}, k_restore {args.k_restore:g}: {s.summary['outcome']} "
        f"{s.summary['halt_reason']}"
    )
    for i, r in enumerate(s.repetition_results):
        dev = np.asarray(r.log["tunnel_dev"]) * 100.0
        ok = dev[np.isfinite(dev)]
        print(
            f"repetition {i + 1}: start {dev[0]:.2f} cm, max {np.nanmax(dev):.2f} cm, end {ok[-1]:.2f} cm, "
            f"{r.duration_s:.1f} s"
        )


if __name__ == "__main__":
    main()
