"""``rehab run EXERCISE.json --robot ur5e --host IP --patient ID ...``: a session on a robot.

Thin: parse, build the backend, open the session store, call
:func:`rehablfd.session.run.run_robot_session`, write the outputs. The flow (refusals,
zeroing, plan, first commands, confirmation, reduced-speed first run) is documented there and in
docs/robot.md.
"""

from __future__ import annotations

import argparse
import contextlib
import csv
import json
import signal
from collections.abc import Iterator
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np

from rehablfd.cli import _args
from rehablfd.errors import InputFileError, MissingDependencyError, RehabError
from rehablfd.runtime.log import Outcome

HELP = (
    "Deliver an exercise on a robot (the UR5e, or the simulation with --robot sim): refuses "
    "without this patient's calibration and registration; --dry-run connects, plans and prints "
    "the first commands without moving; asks before any motion unless --yes."
)


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("exercise", type=Path, help="the exercise JSON file (rehab learn)")
    p.add_argument("--robot", choices=("ur5e", "sim"), required=True, help="which robot")
    p.add_argument(
        "--host",
        type=_args.host,
        help="IP address or host name of the UR controller (--robot ur5e)",
    )
    p.add_argument(
        "--mode",
        default="passive",
        choices=("passive", "assisted", "resistive"),
        help="passive | assisted | resistive (default passive)",
    )
    p.add_argument("--alpha", type=float, help="passive speed factor in (0, 1] (default 0.5)")
    p.add_argument(
        "--patient", type=_args.patient_id, required=True, help="the patient's pseudonymous id"
    )
    _args.add_rom_option(p)
    p.add_argument(
        "--calibration",
        type=Path,
        help="the force model calibrated for this patient on this exercise (required)",
    )
    p.add_argument(
        "--registration", type=Path, help="T_base_body of this patient (required for ur5e)"
    )
    p.add_argument(
        "--limb-length", type=float, help="shoulder-to-wrist length [m] (else the registration's)"
    )
    p.add_argument("--dry-run", action="store_true", help="connect, read, plan, print; never move")
    p.add_argument(
        "--yes",
        action="store_true",
        help="skip the confirmation prompts (scripted runs, no patient attached)",
    )
    p.add_argument(
        "--first-run-speed",
        type=_args.fraction,
        default=0.5,
        help="speed factor in (0, 1] of this patient's first run of this exercise on the UR5e (default 0.5)",
    )
    p.add_argument(
        "--repetitions",
        type=_args.positive_int,
        default=1,
        help="repetitions, >= 1 (out-and-back exercises; default 1)",
    )
    p.add_argument(
        "--max-start-offset",
        type=_args.positive_float,
        default=0.05,
        help="refuse when the handle is farther than this from the start [m] (default 0.05)",
    )
    p.add_argument(
        "--handle-mass",
        type=_args.nonnegative_float,
        help="handle mass [kg], >= 0, sent as the payload (required for ur5e)",
    )
    p.add_argument(
        "--handle-cog",
        type=_args.finite_float,
        nargs=3,
        metavar=("X", "Y", "Z"),
        default=(0.0, 0.0, 0.0),
        help="handle centre of mass in the flange frame [m] (default 0 0 0)",
    )
    p.add_argument(
        "--tcp",
        type=_args.finite_float,
        nargs=6,
        metavar=("X", "Y", "Z", "RX", "RY", "RZ"),
        help="grasp point in the flange frame, a UR pose [m, rad] (else the pendant's TCP)",
    )
    p.add_argument(
        "--connect-timeout",
        type=_args.positive_float,
        default=3.0,
        help="deadline to reach the robot [s] (default 3)",
    )
    p.add_argument(
        "--stale-after",
        type=_args.positive_float,
        default=None,
        metavar="MS",
        help="halt when the robot's measurement is older than this [ms], 1..100 (default 10; the emulator "
        "on a shared machine needs more, docs/robot.md)",
    )
    p.add_argument(
        "--max-period-gap",
        type=_args.positive_float,
        default=20.0,
        metavar="MS",
        help="--robot ur5e: fault when the controller's data stop for, or a loop period takes, longer "
        "than this [ms], 2..250 (default 20; the emulator on a shared machine needs more, docs/robot.md)",
    )
    p.add_argument(
        "--db",
        type=_args.path,
        help="session database (default: $REHAB_DB or ~/.local/share/rehab-lfd)",
    )
    p.add_argument(
        "--out", type=_args.path, help="also write run.json and one CSV log per repetition here"
    )
    _args.add_force_option(p)
    w = p.add_argument_group("trunk watch (--robot ur5e; docs/registration.md, 'Trunk watch')")
    w.add_argument(
        "--trunk-watch",
        action="store_true",
        help="watch the patient's trunk with the wrist camera during the exercise; stop when it "
        "moves beyond the limits, or when the watch fails (needs --registration, --hand-eye)",
    )
    w.add_argument(
        "--hand-eye", type=Path, help="the wrist camera's hand-eye file (rehab register)"
    )
    w.add_argument(
        "--trunk-max-shift",
        type=_args.positive_float,
        default=0.05,
        help="stop when the trunk moves more than this from the registration [m] (default 0.05)",
    )
    w.add_argument(
        "--trunk-max-turn",
        type=_args.positive_float,
        default=10.0,
        help="stop when the trunk turns more than this [deg] (default 10)",
    )
    w.add_argument(
        "--trunk-period",
        type=_args.positive_float,
        default=1.0,
        help="one trunk measurement every this many seconds [s] (default 1)",
    )
    w.add_argument(
        "--camera-serial", help="the wrist RealSense's serial number (default: the first camera)"
    )


def _stale_after_s(ms: float | None) -> float | None:
    if ms is None:
        return None
    if not 1.0 <= ms <= 100.0:
        raise RehabError(f"--stale-after: {ms:g} ms is outside 1..100 ms")
    return ms / 1e3


def _period_gap_s(ms: float) -> float:
    if not 2.0 <= ms <= 250.0:
        raise RehabError(f"--max-period-gap: {ms:g} ms is outside 2..250 ms")
    return ms / 1e3


def _ur5e_backend(args: argparse.Namespace, factor: float) -> Any:
    from rehablfd.backends.factory import make_backend
    from rehablfd.backends.ur5e.config import UrConfig

    if not args.host:
        raise RehabError("--robot ur5e needs --host IP (the UR controller's address)")
    if args.handle_mass is None:
        raise RehabError(
            "--robot ur5e needs --handle-mass KG (and --handle-cog X Y Z): the payload "
            "the controller compensates in the force reading"
        )
    cfg = UrConfig(
        host=args.host,
        connect_timeout_s=args.connect_timeout,
        max_period_gap_s=_period_gap_s(args.max_period_gap),
        handle_mass_kg=args.handle_mass,
        handle_cog_m=tuple(args.handle_cog),
        tcp_in_flange=tuple(args.tcp) if args.tcp else None,
    )
    return make_backend("ur5e", ur_config=cfg, speed_factor=factor)


def _sim_backend(prep: Any) -> tuple[Any, Any]:
    from rehablfd.backends.factory import make_backend, sim_world

    arm = (prep.registration.arm if prep.registration else None) or "right"
    path = prep.exercise.dmp.reference_path(prep.limb_length_m)
    try:
        world = sim_world(prep.limb_length_m, arm)
        world.reset(path.start_position, path.sample(path.s_start).quaternion)
        backend = make_backend("mujoco", world=world)
    except MissingDependencyError as exc:
        raise MissingDependencyError(f"--robot sim: {exc}") from None
    return backend, np.asarray(world.T_base_body, dtype=float)


def _store_session(args: argparse.Namespace, prep: Any) -> tuple[Any, int, bool]:
    from rehablfd.store import SessionStore

    store = SessionStore.open(args.db)
    arm = (prep.registration.arm if prep.registration else None) or "right"
    store.upsert_patient(args.patient, arm, prep.limb_length_m)
    content = args.exercise.read_text(encoding="utf-8")
    ex_id = store.add_exercise(
        prep.exercise.name,
        str(args.exercise),
        content,
        prep.exercise_sha256,
        prep.exercise.source,
        prep.exercise.demonstrator_limb_length,
    )
    done = [
        s
        for s in store.sessions(args.patient, limit=10000)
        if s.backend == "ur5e" and s.exercise_id == ex_id and s.outcome == Outcome.COMPLETED
    ]
    return store, ex_id, args.robot == "ur5e" and not done


def _write_outputs(out: Path, args: argparse.Namespace, results: list[Any]) -> None:
    from rehablfd.runtime.log import LOG_COLUMNS

    try:
        _write_output_files(out, args, results, LOG_COLUMNS)
    except OSError as exc:
        raise InputFileError(
            f"--out {out}: cannot write the run's files ({exc.strerror}); "
            "the session itself is in the session database"
        ) from None


def _write_output_files(
    out: Path, args: argparse.Namespace, results: list[Any], LOG_COLUMNS: Any
) -> None:
    out.mkdir(parents=True, exist_ok=True)
    for i, r in enumerate(results):
        with (out / f"repetition_{i + 1}.csv").open("w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(LOG_COLUMNS)
            w.writerows(np.column_stack([r.log[c] for c in LOG_COLUMNS]).tolist())
    summary = {
        "exercise": str(args.exercise),
        "robot": args.robot,
        "host": args.host,
        "patient": args.patient,
        "mode": args.mode,
        "dry_run": args.dry_run,
        "repetitions": [
            {
                "outcome": r.outcome,
                "halt_reason": r.halt_reason,
                "steps": r.steps,
                "overruns": r.overruns,
                "duration_s": r.duration_s,
                "events": [[e.t, e.kind.value, e.detail] for e in r.events],
            }
            for r in results
        ],
    }
    (out / "run.json").write_text(
        json.dumps(summary, indent=2, default=str) + "\n", encoding="utf-8"
    )


#: the wrist camera's frame rate during a watched exercise [Hz]: the newest frame is at most
#: 1/15 s old, at a quarter of the CPU of 60 Hz
WATCH_FPS = 15


def _check_trunk_watch(args: argparse.Namespace, prep: Any) -> Any:
    """Refusals before anything is contacted; returns the hand-eye calibration (or None)."""
    if not args.trunk_watch:
        if args.hand_eye is not None:
            raise RehabError("--hand-eye is used only with --trunk-watch")
        return None
    from rehablfd.registration.handeye import load_hand_eye

    if args.robot != "ur5e":
        raise RehabError(
            "--trunk-watch needs --robot ur5e (in simulation: rehablfd.sim.cameras.wrist.watch)"
        )
    if prep.registration is None:
        raise RehabError("--trunk-watch needs --registration FILE (the trunk's reference pose)")
    if args.hand_eye is None:
        raise RehabError("--trunk-watch needs --hand-eye FILE (the wrist camera's calibration)")
    return load_hand_eye(args.hand_eye)


@contextlib.contextmanager
def _trunk_watch(args: argparse.Namespace, prep: Any, hand_eye: Any) -> Iterator[Any]:
    """The camera and its thread for a watched exercise (None without --trunk-watch or in a dry
    run); the thread is joined and the camera closed on leaving, on every exit path."""
    if hand_eye is None or args.dry_run:
        yield None
        return
    from rehablfd.geometry import frames
    from rehablfd.registration.trunk_measure import LiveTrunkMeasure
    from rehablfd.registration.trunk_watch import TrunkWatch, TrunkWatchConfig
    from rehablfd.registration.watch_thread import WatchThread

    config = TrunkWatchConfig(args.trunk_max_shift, args.trunk_max_turn, args.trunk_period)
    T_flange_tcp = np.eye(4)
    if args.tcp is not None:
        from rehablfd.backends.ur5e.conversions import pose_from_ur

        T_flange_tcp = frames.from_pose(*pose_from_ur(args.tcp))
    cam = _open_camera(args.camera_serial, hand_eye.intrinsics)
    try:
        watch = TrunkWatch(prep.registration.T_base_body, None, config)
        thread = WatchThread(
            watch,
            cam,
            LiveTrunkMeasure(hand_eye, prep.registration.arm or "right"),
            T_flange_tcp=T_flange_tcp,
            on_close=cam.close,
        )
        with thread:
            yield thread
        if not thread.close():
            print("warning: the trunk watch's camera thread did not end (left as a daemon)")
    finally:
        cam.close()


def _open_camera(serial: str | None, intrinsics: Any) -> Any:
    """The wrist RealSense at the hand-eye calibration's image size (refused otherwise)."""
    from rehablfd.perception.realsense_live import LiveRealSense

    cam = LiveRealSense(
        serial=serial, width=intrinsics.width, height=intrinsics.height, fps=WATCH_FPS
    )
    got = (cam.intrinsics.width, cam.intrinsics.height)
    if got != (intrinsics.width, intrinsics.height):
        cam.close()
        raise RehabError(
            f"--trunk-watch: the camera streams {got[0]}x{got[1]}, the hand-eye file was "
            f"calibrated at {intrinsics.width}x{intrinsics.height}"
        )
    return cam


class Terminated(SystemExit):
    """SIGTERM/SIGHUP during a run, turned into an exception so the robot is stopped on the way out."""


@contextlib.contextmanager
def _terminate_as_exit() -> Iterator[None]:
    """While a session runs, SIGTERM and SIGHUP raise :class:`Terminated` in the main thread (the
    default would end the process without stopping the robot; the watchdog would, 50 ms later)."""

    def handler(signum: int, frame: Any) -> None:
        raise Terminated(f"terminated by signal {signal.Signals(signum).name}")

    previous = {}
    for sig in (signal.SIGTERM, signal.SIGHUP):
        try:
            previous[sig] = signal.signal(sig, handler)
        except (ValueError, OSError):  # not the main thread, or no such signal here
            pass
    try:
        yield
    finally:
        for sig, old in previous.items():
            signal.signal(sig, old)


def run(args: argparse.Namespace) -> int:
    from rehablfd.session.run import RunOptions, prepare, run_robot_session

    opt = RunOptions(
        exercise=args.exercise,
        patient_id=args.patient,
        calibration=args.calibration,
        mode=args.mode,
        alpha=args.alpha,
        robot=args.robot,
        registration=args.registration,
        limb_length_m=args.limb_length,
        dry_run=args.dry_run,
        assume_yes=args.yes,
        first_run_speed=args.first_run_speed,
        repetitions=args.repetitions,
        max_start_offset_m=args.max_start_offset,
        out_dir=args.out,
        stale_after_s=_stale_after_s(args.stale_after),
        rom=_args.rom(args.rom),
    )
    prep = prepare(opt)  # refuses before the store is opened or the robot contacted
    hand_eye = _check_trunk_watch(args, prep)
    if args.out is not None:
        _args.claim_out_dir(
            args.out, args.force, keep=(args.db, args.exercise, args.calibration, args.registration)
        )  # now, not after the session
    store, ex_id, first_run = _store_session(args, prep)
    writers: list[Any] = []

    def open_sink(params: Any) -> Any:
        w = store.start_session(
            mode=args.mode,
            params=asdict(params),
            backend=args.robot,
            scenario=args.host or "",
            patient_id=args.patient,
            exercise_id=ex_id,
        )
        writers.append(w)
        if watcher is not None:
            watcher.sink = w  # the trunk watch's events go to this session's log (control thread)
        return w

    def backend_for(factor: float, prepared: Any) -> tuple[Any, Any]:
        if args.robot == "sim":
            return _sim_backend(prepared)
        return _ur5e_backend(args, factor), None

    watcher: Any = None
    try:
        with _terminate_as_exit(), _trunk_watch(args, prep, hand_eye) as watcher:
            results = run_robot_session(
                opt,
                backend_for,
                prepared=prep,
                first_run=first_run,
                open_sink=open_sink,
                hook=watcher.hook if watcher is not None else None,
                should_stop=watcher.should_stop if watcher is not None else None,
            )
    except BaseException as exc:
        for (
            w
        ) in writers:  # Ctrl-C: interrupted, else aborted; the summary from the log written so far
            w.finish_after(exc)
        store.close()
        raise
    for w in writers:
        last = results[-1] if results else None
        outcome = (
            last.outcome
            if last is not None and last.outcome != Outcome.TIMEOUT
            else Outcome.ABORTED
        )
        w.finish(outcome, last.halt_reason if last else "")
    store.close()
    if args.out is not None:
        _write_outputs(args.out, args, results)
    if args.dry_run:
        return 0
    return 0 if results and all(r.outcome == Outcome.COMPLETED for r in results) else 1
