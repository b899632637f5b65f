"""``rehab register``: the patient's registration from the wrist camera (docs/registration.md).

Three uses::

    rehab register --robot ur5e --host IP --calibrate-hand-eye --hand-eye HE.json [--views 20]
    rehab register --robot ur5e --host IP --hand-eye HE.json --patient ID --out REG.json [--views 4] [--one-posture]
    rehab register --robot sim --patient ID --out REG.json [--limb-length L --trunk-yaw-deg Y]

The first writes the wrist camera's hand-eye calibration (ChArUco board views); the second the
registration ``rehab run`` requires (``T_base_body``, limb length, arm), in two steps unless
``--one-posture``: views in the standard posture for the limb length, then views in the exercise's
start posture for the body frame and the handle; the third registers a
simulated patient through the simulated wrist camera and prints the errors against the truth.
The robot is never moved by this command: the operator poses it between views.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from rehablfd.cli import _args
from rehablfd.errors import RehabError

HELP = (
    "Register the patient with the wrist camera: body frame and limb length from the skeleton, "
    "grasp point from the handle's ArUco markers, fused over several views (or calibrate the "
    "camera's hand-eye extrinsics with --calibrate-hand-eye); writes the file 'rehab run' needs."
)


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--robot", choices=("ur5e", "sim"), required=True, help="the UR5e, or the simulation"
    )
    p.add_argument(
        "--host",
        type=_args.host,
        help="IP address or host name of the UR controller (--robot ur5e)",
    )
    p.add_argument(
        "--hand-eye", type=Path, help="hand-eye file: read (registration) or written (calibration)"
    )
    p.add_argument(
        "--calibrate-hand-eye", action="store_true", help="calibrate the camera mount instead"
    )
    p.add_argument("--patient", type=_args.patient_id, help="the patient's pseudonymous id")
    p.add_argument("--arm", choices=("right", "left"), default="right", help="the exercising arm")
    p.add_argument("--out", type=_args.path, help="registration JSON to write")
    _args.add_force_option(p)
    p.add_argument(
        "--views",
        type=int,
        default=None,
        help="views to take (default 4: side, front, side, front; 20 to calibrate)",
    )
    p.add_argument(
        "--tcp",
        type=_args.finite_float,
        nargs=6,
        metavar=("X", "Y", "Z", "RX", "RY", "RZ"),
        help="the controller's TCP in the flange frame (UR pose; default: the flange)",
    )
    p.add_argument("--serial", help="RealSense serial number (default: the first camera)")
    p.add_argument(
        "--one-posture",
        action="store_true",
        help="take every view in the exercise's start posture (default: two steps, the limb "
        "length in the standard posture first; docs/registration.md)",
    )
    p.add_argument(
        "--limb-length",
        type=float,
        default=0.58,
        help="simulated patient's limb length [m] (--robot sim; default 0.58)",
    )
    p.add_argument(
        "--trunk-yaw-deg",
        type=float,
        default=0.0,
        help="simulated patient's trunk yaw [deg], within +-90 (--robot sim; default 0)",
    )
    p.add_argument(
        "--seed",
        type=_args.seed,
        default=0,
        help="seed of the simulated views, an integer >= 0 (--robot sim; default 0)",
    )


def _print_result(reg: object) -> None:
    r = reg  # CameraRegistration
    print(
        f"registered from {r.n_views} view(s): limb length {r.limb_length_m:.3f} m "  # type: ignore[attr-defined]
        f"(+-{r.limb_sem_m * 1e3:.1f} mm), body origin in base {r.T_base_body[:3, 3].round(3).tolist()} m "  # type: ignore[attr-defined]
        f"(+-{r.origin_sem_m * 1e3:.1f} mm), grasp point {r.T_base_grasp[:3, 3].round(3).tolist()} m"
    )  # type: ignore[attr-defined]
    for line in r.rejected:  # type: ignore[attr-defined]
        print(f"  rejected {line}")


def _need(args: argparse.Namespace, *names: str) -> None:
    for n in names:
        if getattr(args, n.replace("-", "_")) is None:
            raise RehabError(f"rehab register: --{n} is required here")


def _run_sim(args: argparse.Namespace) -> int:
    import os

    os.environ.setdefault("MUJOCO_GL", "egl")
    from rehablfd.backends.factory import sim_world
    from rehablfd.session.files import save_registration
    from rehablfd.sim.cameras.wrist.register import register_in_simulation, registration_errors

    world = sim_world(args.limb_length, args.arm, trunk_yaw_deg=args.trunk_yaw_deg)
    world.reset()
    reg = register_in_simulation(world, views=args.views or 4, seed=args.seed)
    _print_result(reg)
    errors = registration_errors(world, reg)
    print(json.dumps({k: round(v, 5) for k, v in errors.items()}))
    args.out.parent.mkdir(parents=True, exist_ok=True)
    save_registration(args.out, reg.registration(args.patient))
    print(f"wrote {args.out}")
    return 0


def _run_ur5e(args: argparse.Namespace) -> int:
    import numpy as np

    from rehablfd.backends.ur5e import wrist_camera as live
    from rehablfd.backends.ur5e.conversions import pose_from_ur
    from rehablfd.geometry import frames
    from rehablfd.perception.realsense_live import LiveRealSense
    from rehablfd.registration import views
    from rehablfd.registration.charuco import BoardSpec
    from rehablfd.registration.handeye import load_hand_eye, save_hand_eye
    from rehablfd.session.files import save_registration

    _need(args, "host", "hand-eye")
    he = None
    if not args.calibrate_hand_eye:  # check the files before touching any hardware
        _need(args, "patient", "out")
        he = load_hand_eye(args.hand_eye)
    T_flange_tcp = np.eye(4) if args.tcp is None else frames.from_pose(*pose_from_ur(args.tcp))
    receive = live.connect_receive(args.host)
    with LiveRealSense(serial=args.serial) as cam:
        wrist = live.RobotWristCamera(receive, iter(cam), cam.intrinsics, T_flange_tcp, input)
        if args.calibrate_hand_eye:
            captured = views.capture_views(
                wrist,
                args.views or 20,
                print,
                what="the ChArUco board (tilt the wrist differently each time)",
            )
            he = views.calibrate_from_views(captured, BoardSpec(), print)
            save_hand_eye(args.hand_eye, he)
            print(
                f"hand-eye: residual {he.residual_translation_m * 1e3:.1f} mm / {he.residual_rotation_deg:.2f} deg "
                f"over {he.n_poses} poses; wrote {args.hand_eye}"
            )
            return 0
        assert he is not None
        if args.one_posture:
            captured = views.capture_views(wrist, args.views or 4, print)
        else:
            standard, captured = views.capture_two_postures(wrist, args.views or 4, print)
    if args.one_posture:
        reg = views.register_from_views(captured, he, args.arm)
    else:
        reg = views.register_two_postures(standard, captured, he, args.arm)
    _print_result(reg)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    save_registration(args.out, reg.registration(args.patient))
    print(f"wrote {args.out}")
    return 0


def run(args: argparse.Namespace) -> int:
    if args.views is not None and args.views < 1:
        raise RehabError(f"--views: expected >= 1, got {args.views}")
    if args.out is not None:
        _args.claim_out_files((args.out,), args.force)
    if args.hand_eye is not None and args.calibrate_hand_eye:
        _args.claim_out_files((args.hand_eye,), args.force, "--hand-eye")
    if args.robot == "sim":
        _need(args, "patient", "out")
        return _run_sim(args)
    return _run_ur5e(args)
