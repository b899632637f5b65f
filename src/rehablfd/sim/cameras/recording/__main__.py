"""``python -m rehablfd.sim.cameras.recording``: render a synthetic RGB-D demonstration.

Example::

    python -m rehablfd.sim.cameras.recording elbow_flexion out/elbow --duration 6 --fps 15
    python -m rehablfd.sim.cameras.recording shoulder_rotation out/rot.db3 --format db3 --yaw -20
"""

from __future__ import annotations

import argparse
import sys
import time

from rehablfd.errors import RehabError
from rehablfd.sim.bodies.human import PHENOTYPES, parse_phenotype
from rehablfd.sim.bodies.motions import EXERCISES
from rehablfd.sim.cameras.recording.generator import BODIES, SCENARIOS, render_demonstration
from rehablfd.sim.cameras.recording.ground_truth import ground_truth_path
from rehablfd.sim.cameras.scene import CameraConfig


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="python -m rehablfd.sim.cameras.recording",
        description="Render a synthetic RGB-D demonstration of a rehabilitation exercise (MuJoCo, "
        "MUJOCO_GL=egl) with exact ground truth beside it.",
    )
    p.add_argument("exercise", choices=EXERCISES)
    p.add_argument(
        "out", help="recording folder to create (--format folder) or .db3 file (--format db3)"
    )
    p.add_argument("--format", dest="fmt", choices=("folder", "db3"), default="folder")
    p.add_argument(
        "--limb-length", type=float, default=0.55, help="shoulder->wrist length [m] (0.55)"
    )
    p.add_argument(
        "--yaw", type=float, default=0.0, help="trunk yaw [deg], + turns the person left (0)"
    )
    p.add_argument("--arm", choices=("right", "left"), default="right")
    p.add_argument("--duration", type=float, default=6.0, help="clip length [s] (6)")
    p.add_argument("--fps", type=float, default=15.0, help="frame rate [Hz] (15)")
    p.add_argument("--repetitions", type=int, default=2)
    p.add_argument(
        "--sway", type=float, default=0.0, help="sway amplitude of the whole person [m] (0)"
    )
    p.add_argument("--width", type=int, default=640)
    p.add_argument("--height", type=int, default=480)
    p.add_argument("--distance", type=float, default=1.8, help="camera distance in front [m] (1.8)")
    p.add_argument(
        "--camera-height",
        type=float,
        default=None,
        help="camera height [m] (default: 0.10 m above the shoulders, 1.55 m for L = 0.55 m)",
    )
    p.add_argument("--scenario", choices=SCENARIOS, default="single")
    p.add_argument("--color-format", choices=("jpg", "png"), default="jpg")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument(
        "--body",
        choices=BODIES,
        default="capsules",
        help="capsules (default) or human: the anny MakeHuman body (needs rehab-lfd[human])",
    )
    p.add_argument(
        "--phenotype",
        choices=tuple(PHENOTYPES),
        default=None,
        help="named human phenotype (--body human; default a 1.75 m man)",
    )
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    camera = CameraConfig(
        distance_m=args.distance, height_m=args.camera_height, width=args.width, height=args.height
    )
    t0 = time.perf_counter()
    try:
        path = render_demonstration(
            args.exercise,
            args.out,
            limb_length=args.limb_length,
            trunk_yaw_deg=args.yaw,
            arm=args.arm,
            duration_s=args.duration,
            fps=args.fps,
            seed=args.seed,
            fmt=args.fmt,
            scenario=args.scenario,
            repetitions=args.repetitions,
            sway_m=args.sway,
            camera=camera,
            color_format=args.color_format,
            body=args.body,
            phenotype=parse_phenotype(args.phenotype) if args.phenotype else None,
        )
    except RehabError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    n = max(1, round(args.duration * args.fps))
    dt = time.perf_counter() - t0
    print(
        f"wrote {path} ({n} frames, {1000 * dt / n:.0f} ms/frame); ground truth {ground_truth_path(path)}"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
