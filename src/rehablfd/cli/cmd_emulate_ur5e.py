"""``rehab emulate-ur5e [--host 127.0.0.1] ...``: a UR5e controller emulator on loopback for
``rehab run --robot ur5e`` (docs/robot.md, "The controller emulator").

Serves RTDE (30004), the dashboard (29999) and the script port (30003) as ur_rtde 1.6.5 uses
them, moves the MuJoCo UR5e holding a simulated patient, writes the patient's true registration
(``--registration-out``), and stops on SIGTERM / Ctrl-C or after ``--idle-timeout`` seconds
without a client. It is not URSim: docs/robot.md lists what it does not emulate.
"""

from __future__ import annotations

import argparse
import json
import math
import signal
import sys
from pathlib import Path
from typing import Any

from rehablfd.cli import _args

HELP = (
    "Emulate a UR5e controller on loopback for 'rehab run --robot ur5e --host 127.0.0.1': RTDE, "
    "dashboard and script port as ur_rtde uses them, moving the simulated UR5e and patient; "
    "writes the patient's registration; stops on SIGTERM or when idle."
)

FAULT_KINDS = ("drop", "script-stop", "protective-stop", "silent", "ft-drift", "late")


def fault_spec(text: str) -> tuple[str, float | None, float]:
    """``KIND[=VALUE]@SECONDS`` → (kind, value, seconds after the first speedL)."""
    head, sep, when = text.partition("@")
    kind, eq, value = head.partition("=")
    if kind not in FAULT_KINDS:
        raise argparse.ArgumentTypeError(
            f"unknown fault {kind!r}: expected one of {', '.join(FAULT_KINDS)}"
        )
    try:
        at = float(when) if sep else 0.0
        val = float(value) if eq else None
    except ValueError:
        raise argparse.ArgumentTypeError(f"fault {text!r}: expected KIND[=VALUE]@SECONDS") from None
    if not (0.0 <= at < 1e6) or (val is not None and not (math.isfinite(val) and abs(val) < 1e6)):
        raise argparse.ArgumentTypeError(f"fault {text!r}: SECONDS must be >= 0 and VALUE finite")
    return kind, val, at


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--host",
        default="127.0.0.1",
        help="loopback address to serve on (default 127.0.0.1; any 127.x.y.z, never another network)",
    )
    p.add_argument(
        "--exercise",
        type=Path,
        help="exercise JSON: the patient sits with the hand at its start "
        "and, in an active scenario, pushes along its path (default: the arm's default start pose)",
    )
    p.add_argument(
        "--patient-limb-length",
        type=float,
        default=0.55,
        metavar="L",
        help="the simulated patient's shoulder-to-wrist length [m] (default 0.55)",
    )
    p.add_argument(
        "--arm",
        choices=("right", "left"),
        default="right",
        help="the exercising arm (default right)",
    )
    p.add_argument(
        "--patient",
        default="P1",
        metavar="ID",
        help="patient id written into the registration (default P1)",
    )
    p.add_argument(
        "--scenario",
        default="nominal",
        help="the patient's behaviour, as 'rehab simulate --scenario' (default nominal; needs --exercise "
        "for any behaviour but a relaxed arm)",
    )
    p.add_argument(
        "--mode",
        default="passive",
        help="the mode the patient behaves for: passive (relaxed), assisted or resistive (pushes "
        "along the path) (default passive)",
    )
    p.add_argument(
        "--calibration",
        type=Path,
        metavar="MODEL.json",
        help="the force model 'rehab run' gets: sizes the scenario's disturbances from its corridor as "
        "'rehab simulate --calibration' does (without it: the fixed sizes of a run without a corridor)",
    )
    p.add_argument(
        "--seed",
        type=_args.seed,
        default=0,
        help="seed of the patient and the F/T noise (default 0)",
    )
    p.add_argument(
        "--registration-out",
        type=_args.path,
        metavar="REG.json",
        help="write the patient's true registration (T_base_body, limb length, arm) here",
    )
    p.add_argument(
        "--idle-timeout",
        type=_args.positive_float,
        default=60.0,
        metavar="S",
        help="stop after this many seconds without any client (default 60)",
    )
    p.add_argument(
        "--fault",
        type=fault_spec,
        action="append",
        default=[],
        metavar="KIND[=VALUE]@S",
        help=f"inject a fault S seconds after the first speedL (repeatable): {', '.join(FAULT_KINDS)}; "
        "VALUE: ft-drift N/s (default 5), late seconds (default 0.1)",
    )
    p.add_argument(
        "--realtime",
        type=int,
        nargs="?",
        const=10,
        default=0,
        metavar="PRIORITY",
        help="run the 500 Hz period thread under SCHED_FIFO (default priority 10; Linux, needs "
        "CAP_SYS_NICE); without it the period timing follows the machine's load (docs/robot.md)",
    )
    p.add_argument(
        "--stats-out",
        type=_args.path,
        metavar="STATS.json",
        help="write the emulator's counters and period timing here when it stops",
    )


def _sim_modules() -> tuple[Any, Any, Any]:
    try:
        from rehablfd.experiments import placement, session
        from rehablfd.session import plan
    except ModuleNotFoundError as exc:
        from rehablfd.errors import MissingDependencyError

        raise MissingDependencyError(
            f"rehab emulate-ur5e needs '{exc.name}': pip install 'rehab-lfd[sim,robot]'"
        ) from exc
    return placement, session, plan


def scenario_behaviour(args: argparse.Namespace, exercise: Any, path: Any) -> Any:
    """The patient's behaviour for the options, with the scenario's context as ``rehab simulate``
    builds it: the main joint from the exercise's name (its lever arm and direction size the
    joint scenarios), the corridor of ``--calibration`` when given (it sizes the disturbances)."""
    _, session, plan = _sim_modules()
    from rehablfd.experiments import kinematics
    from rehablfd.experiments.scenarios import get_scenario

    corridor = None
    if args.calibration is not None:
        from rehablfd.files import file_sha256
        from rehablfd.learning.exercise import load_calibration

        corridor = plan.corridor_from(
            load_calibration(args.calibration, None, file_sha256(args.exercise))
        )
    params = plan.build_params(args.mode, exercise.dmp.tau, {})
    ctx = session._scenario_context(
        args.mode,
        exercise.dmp.tau / session.nominal_kappa(params),
        kinematics.main_joint_for(exercise.name),
        path,
        args.patient_limb_length,
        args.seed,
        frozenset(),
        corridor,
    )
    return get_scenario(args.scenario).behaviour(ctx)


def build(args: argparse.Namespace) -> tuple[Any, Any]:
    """(EmulatedController, T_base_body) for the options (the world reset at the start)."""
    import numpy as np

    from rehablfd.backends.mujoco_ur5e import MujocoUR5eBackend
    from rehablfd.backends.ur5e.emulator import EmulatedController
    from rehablfd.backends.ur5e.emulator.patient_view import ExerciseView, WhileCommanded
    from rehablfd.errors import ParameterError

    if not 0.35 <= args.patient_limb_length <= 0.85:
        raise ParameterError(
            f"--patient-limb-length: {args.patient_limb_length:g} m is outside 0.35..0.85"
        )
    placement, _, _ = _sim_modules()
    view = None
    if args.exercise is not None:
        from rehablfd.learning.exercise import load_exercise

        ex = load_exercise(args.exercise)
        path = ex.dmp.reference_path(args.patient_limb_length)
        behaviour = scenario_behaviour(
            args, ex, path
        )  # bad options are refused before the world is built
        world = placement.sim_world(
            placement.PatientSetup(
                limb_length=args.patient_limb_length, arm=args.arm, seed=args.seed
            )
        )
        T_base_body = np.asarray(world.T_base_body, dtype=float).copy()
        placement.place(world, T_base_body, path.sample(path.s_start))
        view = ExerciseView(path, T_base_body, np.asarray(world.T_world_base, dtype=float))
        world.set_behaviour(WhileCommanded(behaviour, view))
    elif args.scenario != "nominal" or args.mode != "passive" or args.calibration is not None:
        raise ParameterError(
            "--scenario / --mode / --calibration need --exercise (the patient pushes along its path)"
        )
    else:
        world = placement.sim_world(
            placement.PatientSetup(
                limb_length=args.patient_limb_length, arm=args.arm, seed=args.seed
            )
        )
        T_base_body = np.asarray(world.T_base_body, dtype=float).copy()
        world.reset()
    controller = EmulatedController(MujocoUR5eBackend(world), on_period=view)
    return controller, T_base_body


def stats_of(emulator: Any) -> dict[str, Any]:
    import numpy as np

    c, t = emulator.controller, emulator.timing
    comp = np.asarray(t.tick_compute_s, dtype=float) * 1e3
    return {
        "stop_reason": emulator.stop_reason,
        "periods": t.periods,
        "late_periods": t.late_periods,
        "skipped_periods": t.skipped_periods,
        "max_lateness_ms": t.max_lateness_s * 1e3,
        "realtime_priority": emulator.realtime_priority,
        "faults_injected": [[kind, at] for kind, at in t.faults_injected],
        "realtime_error": emulator.realtime_error,
        "tick_compute_ms_p50": float(np.percentile(comp, 50)) if comp.size else None,
        "tick_compute_ms_p99": float(np.percentile(comp, 99)) if comp.size else None,
        "speedl_periods": c.stats.speedl_periods,
        "commands": {str(k): v for k, v in sorted(c.stats.commands.items())},
        "bad_packages": c.stats.bad_packages,
        "watchdog_stops": c.stats.watchdog_stops,
        "programs_started": c.stats.programs_started,
        "safety_mode": c.safety_mode,
        "first_speedl_stamp": c.stats.first_speedl_stamp
        if math.isfinite(c.stats.first_speedl_stamp)
        else None,
        "ft_drift_since_stamp": c.faults.drift_since_s
        if math.isfinite(c.faults.drift_since_s)
        else None,
        "runtime_state": c.runtime_state,
        "final_tcp_speed": float(np.linalg.norm(c.backend.read().tcp_twist[:3])),
        "messages": c.messages[-20:],
    }


def run(args: argparse.Namespace) -> int:
    from rehablfd.backends.ur5e.emulator import Ur5eEmulator, check_loopback

    check_loopback(args.host)
    if args.registration_out is not None:
        _args.check_out_file(args.registration_out, "--registration-out")
    if args.stats_out is not None:
        _args.check_out_file(args.stats_out, "--stats-out")
    controller, T_base_body = build(args)
    emulator = Ur5eEmulator(
        controller,
        host=args.host,
        idle_timeout_s=args.idle_timeout,
        fault_schedule=list(args.fault),
        realtime_priority=args.realtime,
    )
    if args.registration_out is not None:
        from rehablfd.registration.result import Registration
        from rehablfd.session.files import save_registration

        save_registration(
            args.registration_out,
            Registration(args.patient, T_base_body, args.patient_limb_length, args.arm),
        )

    def on_signal(signum: int, frame: Any) -> None:
        emulator.stop(f"signal {signal.Signals(signum).name}")

    previous = {s: signal.signal(s, on_signal) for s in (signal.SIGTERM, signal.SIGINT)}
    try:
        emulator.start()
        print(
            f"rehab emulate-ur5e: serving a UR5e on {args.host} (RTDE 30004, dashboard 29999, script 30003); "
            f"stops after {args.idle_timeout:g} s without a client",
            flush=True,
        )
        emulator.wait(0.3)
        if emulator.realtime_error:
            print(
                f"rehab emulate-ur5e: warning: {emulator.realtime_error}",
                file=sys.stderr,
                flush=True,
            )
        emulator.wait()
    finally:
        emulator.stop(emulator.stop_reason or "stopped")
        for s, h in previous.items():
            signal.signal(s, h)
        if args.stats_out is not None:
            Path(args.stats_out).write_text(
                json.dumps(stats_of(emulator), indent=2) + "\n", encoding="utf-8"
            )
    print(f"rehab emulate-ur5e: stopped ({emulator.stop_reason})", file=sys.stderr, flush=True)
    return 0
