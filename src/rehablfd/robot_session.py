"""The operator flow of a session on a robot (``rehab run``): refuse, connect, check, zero, plan,
show, confirm, move, and stop on every exit.

Steps, in order (nothing moves before step 7)::

    1. files      exercise, calibration made for THIS patient and THIS exercise file, registration
                  T_base_body (required for the UR5e): any problem refuses before connecting
    2. connect    the backend (UR5e: probes with a deadline, safety mode, payload); read once
    3. zero       F/T sensor with the handle unloaded                         (not in --dry-run)
    4. attach     the patient relaxed; force at rest reported; re-zero relaxed (not in --dry-run)
    5. plan       the exercise scaled to the patient, translated to where the handle is
                  (refused if that is more than max_start_offset_m from the learned start)
    6. show       the plan and the first commands, computed by the controller without sending
                  --dry-run stops here
    7. confirm    an explicit prompt (skipped only with --yes), then runtime.run_session;
                  a first run of this patient on this exercise on the robot runs at
                  first_run_speed (pace, speed and the backend's limits scaled)
    8. between repetitions: force-at-rest check (DriftMonitor) → re-zero, or stop on drift

The backend's context manager and ``run_session`` both stop the robot on every exit path; no
prompt is shown after the first motion command (the watchdog is armed then).

File formats (registration, calibration) are documented in docs/robot.md.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rehablfd.backends.base import Backend, RobotReading
from rehablfd.backends.ur5e.drift import DriftConfig, DriftMonitor, RestAssessment, assess_rest
from rehablfd.control.modes import mode_from_name
from rehablfd.control.params import ControllerParams
from rehablfd.control.step import step
from rehablfd.control.types import initial_state
from rehablfd.errors import HardwareError, InputFileError, ParameterError, RehabError
from rehablfd.files import file_sha256, read_versioned_json
from rehablfd.geometry import frames
from rehablfd.geometry import quaternion as quat
from rehablfd.learning.exercise import (  # noqa: F401  (load/save_calibration: re-exported)
    VERSION,
    Exercise,
    load_calibration,
    load_exercise,
    save_calibration,
)
from rehablfd.learning.force_model import ForceModel
from rehablfd.learning.gmr_corridor import RUNTIME_MIN_SIGMA_N
from rehablfd.learning.plausibility import LIMB_LENGTH_RANGE_M
from rehablfd.patient_id import check_patient_id
from rehablfd.patients.feasibility import check_reference, patient_arm
from rehablfd.patients.rom import RangeOfMotion
from rehablfd.runtime import (
    BodyFrameConverter,
    LogSink,
    SessionResult,
    SessionSetup,
    StepHook,
    StopPoll,
    run_session,
)

Array = NDArray[np.float64]
Ask = Callable[[str], str]
Say = Callable[[str], None]

REGISTRATION_FORMAT = "rehab-lfd/registration"
REST_SAMPLES = 200  # 0.4 s at 500 Hz
REST_ATTEMPTS = 3
CLOSED_PATH_TOL_M = 0.01  # an exercise "ends where it starts" within this [m]


# ---------------------------------------------------------------------------- files
def _read(path: str | Path, fmt: str, what: str) -> dict[str, Any]:
    return read_versioned_json(path, fmt, VERSION, what)


@dataclass(frozen=True, eq=False)
class Registration:
    """Where the patient sits: ``T_base_body`` (4, 4), and optionally the limb length [m] and arm."""

    patient_id: str
    T_base_body: Array
    limb_length_m: float | None = None
    arm: str | None = None


def load_registration(path: str | Path, patient_id: str) -> Registration:
    """Read a registration file made for ``patient_id`` (InputFileError otherwise)."""
    doc = _read(path, REGISTRATION_FORMAT, "registration")
    if doc.get("patient_id") != patient_id:
        raise InputFileError(
            f"registration {path}: made for patient {doc.get('patient_id')!r}, not {patient_id!r}"
        )
    try:
        T = frames.check_transform(np.asarray(doc.get("T_base_body"), dtype=float), "T_base_body")
    except (ParameterError, TypeError, ValueError) as exc:
        raise InputFileError(f"registration {path}: field 'T_base_body': {exc}") from None
    limb, arm = doc.get("limb_length_m"), doc.get("arm")
    if limb is not None and not (isinstance(limb, (int, float)) and 0.2 < float(limb) < 1.2):
        raise InputFileError(
            f"registration {path}: field 'limb_length_m': {limb!r} m is not a human arm"
        )
    if arm is not None and arm not in ("right", "left"):
        raise InputFileError(
            f"registration {path}: field 'arm': expected 'right' or 'left', got {arm!r}"
        )
    return Registration(patient_id, T, None if limb is None else float(limb), arm)


def save_registration(path: str | Path, reg: Registration) -> None:
    """Write a registration file (inverse of :func:`load_registration`)."""
    check_patient_id(reg.patient_id)
    doc = {
        "format": REGISTRATION_FORMAT,
        "version": VERSION,
        "patient_id": reg.patient_id,
        "T_base_body": np.asarray(reg.T_base_body, dtype=float).tolist(),
        "limb_length_m": reg.limb_length_m,
        "arm": reg.arm,
    }
    Path(path).write_text(json.dumps(doc, indent=2) + "\n", encoding="utf-8")


# ---------------------------------------------------------------------------- parameters and plan
def controller_tau(ex: Exercise) -> float:
    """The controller's τ [s]: the demonstration's duration (docs/conventions.md). The phase rate
    of :func:`rehablfd.control.law.phase_rate` is ``ṡ = −α_s κ s / τ``, so κ = 1 is the
    demonstration's pace with this τ."""
    return float(ex.duration)


def build_params(mode: str, ex: Exercise, alpha: float | None = None) -> ControllerParams:
    """Controller parameters of ``mode`` for ``ex`` (passive: ``alpha``, default 0.5)."""
    overrides: dict[str, float] = {}
    if mode.strip().lower() == "passive":
        overrides["alpha"] = 0.5 if alpha is None else float(alpha)
    elif alpha is not None:
        raise ParameterError(f"--alpha: only the passive mode takes a speed factor, not {mode!r}")
    return ControllerParams(mode=mode_from_name(mode, **overrides), tau=controller_tau(ex))


def first_run_params(params: ControllerParams, factor: float) -> ControllerParams:
    """``params`` for a reduced-speed first run: pace cap κ_max, passive ε and the speed caps
    scaled by ``factor`` ∈ (0, 1]."""
    if not (math.isfinite(factor) and 0.0 < factor <= 1.0):
        raise ParameterError(f"--first-run-speed: expected a factor in (0, 1], got {factor!r}")
    mode = params.mode
    if mode.gamma == 0.0:  # passive: ε is the pace
        mode = replace(mode, eps=mode.eps * factor, eps_min=min(mode.eps_min, mode.eps * factor))
    kappa_max = max(params.kappa_max * factor, mode.eps)
    v_max = params.v_max * factor
    return replace(
        params,
        mode=mode,
        kappa_max=kappa_max,
        v_max=v_max,
        w_max=params.w_max * factor,
        reverse_speed=min(params.reverse_speed, v_max),
    )


def plan_from_reading(
    ex: Exercise,
    limb_length_m: float,
    corridor: Any,
    params: ControllerParams,
    T_base_body: Array,
    reading: RobotReading,
    max_start_offset_m: float,
    max_duration_s: float,
) -> tuple[SessionSetup, float]:
    """The session set-up, starting where the handle is.

    The learned exercise, scaled to ``limb_length_m``, is translated by the offset between the
    handle and the learned start, and its orientations rotated by the handle-to-wrist rotation
    at the start, so the robot begins exactly where it is (no approach move).

    Returns:
        (set-up, the start offset [m]).

    Raises:
        HardwareError: the handle is farther than ``max_start_offset_m`` from the start.
    """
    conv = BodyFrameConverter(T_base_body)
    m = conv.measurement(reading)
    p_now, q_now = np.asarray(m.position, float), quat.normalize(np.asarray(m.quaternion, float))
    learned = ex.dmp.reference_path(limb_length_m)
    p0 = learned.start_position
    offset = float(np.linalg.norm(p_now - p0))
    if offset > max_start_offset_m:
        raise HardwareError(
            f"the handle is {offset * 100:.1f} cm from the exercise's start (limit "
            f"{max_start_offset_m * 100:.1f} cm): bring the robot to the start (body frame "
            f"{np.round(p0, 3).tolist()} m) or check the registration"
        )
    q_start = learned.sample(learned.s_start).quaternion
    q_goal = learned.sample(learned.s_end).quaternion
    q_off = quat.multiply(quat.conjugate(q_start), q_now)  # wrist → handle at the start
    shift = p_now - p0
    path = ex.dmp.reference_path(
        limb_length_m,
        start=p_now,
        goal=learned.goal_position + shift,
        start_quaternion=q_now,
        goal_quaternion=quat.normalize(quat.multiply(q_goal, q_off)),
    )
    setup = SessionSetup(
        path=path,
        corridor=corridor,
        params=params,
        T_base_body=T_base_body,
        max_duration_s=max_duration_s,
    )
    return setup, offset


def preview_commands(setup: SessionSetup, reading: RobotReading, n: int, dt: float) -> Array:
    """The first ``n`` base-frame twists (n, 6) [m/s, rad/s] the controller would send if the
    robot stayed where it is — computed, never sent (``--dry-run``)."""
    conv = BodyFrameConverter(setup.T_base_body)
    m = conv.measurement(reading)
    state = initial_state(setup.path, m.stamp, setup.params.a_max)
    out = np.zeros((n, 6))
    for i in range(n):
        mi = replace(m, stamp=m.stamp + i * dt)
        result = step(state, mi, setup.params, setup.path, setup.corridor, dt)
        state = result.state
        out[i] = conv.twist_to_base(result.command.linear, result.command.angular)
    return out


# ---------------------------------------------------------------------------- the robot side
def rest_forces(backend: Backend, n_samples: int = REST_SAMPLES) -> Array:
    """``n_samples`` wrenches (n, 6) read one period apart with the robot still (nothing sent)."""
    rows = np.zeros((n_samples, 6))
    for i in range(n_samples):
        r = backend.read()
        if r.fault:
            raise HardwareError(f"while measuring the force at rest: {r.fault}")
        rows[i] = r.wrench
        backend.wait_period()
    return rows


def relaxed_zero(backend: Backend, say: Say, drift: DriftConfig) -> RestAssessment:
    """With the patient attached and relaxed: report the resting load, zero, check it is ~0.

    Raises:
        HardwareError: the patient does not come to rest in :data:`REST_ATTEMPTS` windows, or
            the force is not ~0 right after zeroing (sensor problem).
    """
    for _ in range(REST_ATTEMPTS):
        a = assess_rest(rest_forces(backend), drift)
        if a.advice != "not_at_rest":
            break
        say(f"  {a.message}")
    else:
        raise HardwareError("the patient's arm did not come to rest: not starting")
    say(f"  resting load on the handle {a.offset:.1f} N; zeroing with the arm relaxed")
    backend.zero_ft_sensor()
    check = assess_rest(rest_forces(backend), drift)
    if check.advice in ("fault", "rezero"):
        raise HardwareError(f"after zeroing: {check.message}")
    return check


def start_motion(
    backend: Backend,
    setup: SessionSetup,
    sink: LogSink | None = None,
    should_stop: StopPoll | None = None,
    hook: StepHook | None = None,
) -> SessionResult:
    """The one place a robot session starts moving: :func:`rehablfd.runtime.run_session`."""
    return run_session(backend, setup, sink=sink, hook=hook, should_stop=should_stop)


def confirm(ask: Ask, question: str) -> bool:
    """True only for an explicit yes; no answer (end of input) is a no."""
    try:
        answer = ask(f"{question} [y/N] ")
    except EOFError:
        return False
    return answer.strip().lower() in ("y", "yes")


# ---------------------------------------------------------------------------- the flow
@dataclass(frozen=True)
class RunOptions:
    """What ``rehab run`` was asked to do (see :mod:`rehablfd.cli.cmd_run`)."""

    exercise: Path
    patient_id: str
    calibration: Path | None
    mode: str = "passive"
    alpha: float | None = None
    robot: str = "ur5e"
    registration: Path | None = None
    limb_length_m: float | None = None
    dry_run: bool = False
    assume_yes: bool = False
    first_run_speed: float = 0.5
    repetitions: int = 1
    corridor_k: float = 5.0
    max_start_offset_m: float = 0.05
    preview_steps: int = 5
    max_duration_s: float = 120.0
    out_dir: Path | None = None
    #: the controller's staleness limit [s] (None: ControllerParams' 10 ms); looser only for the
    #: controller emulator on a shared machine (docs/robot.md)
    stale_after_s: float | None = None
    #: the patient's range of motion (None: normal adult ranges), checked against the scaled path
    rom: RangeOfMotion | None = None


@dataclass(frozen=True, eq=False)
class Prepared:
    """Everything checked before a robot is contacted."""

    exercise: Exercise
    exercise_sha256: str
    model: ForceModel
    registration: Registration | None
    limb_length_m: float
    params: ControllerParams


def prepare(opt: RunOptions) -> Prepared:
    """Step 1: load and cross-check the files; refuse (RehabError) before touching the robot."""
    ex = load_exercise(opt.exercise)
    sha = file_sha256(opt.exercise)
    if opt.calibration is None:
        raise RehabError(
            f"no calibration for patient {opt.patient_id!r}: a session needs the force model "
            "calibrated for this patient on this exercise (--calibration FILE)"
        )
    model = load_calibration(opt.calibration, opt.patient_id, sha)
    reg = None if opt.registration is None else load_registration(opt.registration, opt.patient_id)
    if reg is None and opt.robot == "ur5e":
        raise RehabError(
            f"no registration for patient {opt.patient_id!r}: the UR5e needs T_base_body "
            "(--registration FILE) to place the exercise"
        )
    limb = (
        opt.limb_length_m if opt.limb_length_m is not None else (reg.limb_length_m if reg else None)
    )
    if limb is None:
        raise RehabError(
            "the patient's limb length is unknown: give --limb-length M or a registration with it"
        )
    lo, hi = LIMB_LENGTH_RANGE_M
    if not (math.isfinite(limb) and lo <= limb <= hi):  # before the store is opened or the robot contacted
        raise ParameterError(f"limb length: {limb!r} m is not a human arm (expected {lo:g}..{hi:g} m)")
    if opt.repetitions < 1:
        raise ParameterError(f"--repetitions: expected >= 1, got {opt.repetitions}")
    # the scaled path against the patient's arm, before anything moves (reach, segments, ROM)
    check_reference(ex.dmp.reference_path(float(limb)), patient_arm(float(limb), reg.arm if reg and reg.arm else "right",
                                                                   opt.rom))
    params = build_params(opt.mode, ex, opt.alpha)
    if opt.stale_after_s is not None:
        params = replace(params, stale_after=float(opt.stale_after_s))
    return Prepared(ex, sha, model, reg, float(limb), params)


def _fmt_twists(twists: Array) -> list[str]:
    lines = ["    step   vx     vy     vz  [mm/s]   wx     wy     wz  [deg/s]"]
    for i, t in enumerate(twists):
        v, w = t[:3] * 1e3, np.degrees(t[3:])
        lines.append(
            f"    {i:4d} {v[0]:6.1f} {v[1]:6.1f} {v[2]:6.1f}        {w[0]:6.2f} {w[1]:6.2f} {w[2]:6.2f}"
        )
    return lines


def run_robot_session(
    opt: RunOptions,
    make_backend: Callable[[float, Prepared], tuple[Any, Array | None]],
    *,
    ask: Ask = input,
    say: Say = print,
    prepared: Prepared | None = None,
    first_run: bool = True,
    open_sink: Callable[[ControllerParams], LogSink] | None = None,
    hook: StepHook | None = None,
    should_stop: StopPoll | None = None,
) -> list[SessionResult]:
    """Steps 2–8 (see the module docstring) after :func:`prepare`.

    Args:
        opt: the request.
        make_backend: ``(speed_factor, prepared) -> (backend, T_base_body or None)``; the
            backend is unconnected; ``T_base_body`` overrides the registration (simulation).
        ask: the prompt function (``input``); say: the print function.
        prepared: the result of :func:`prepare` for ``opt`` (computed here when ``None``).
        first_run: whether this is the patient's first run of this exercise on this robot
            (reduced speed ``opt.first_run_speed``).
        open_sink: called once, right before the first motion, with the parameters used; returns
            where the runtime logs (a session-store writer). Not called for a dry run.
        hook, should_stop: passed to every repetition's ``run_session`` (the trunk watch:
            :class:`rehablfd.registration.watch_thread.WatchThread`).

    Returns:
        The repetitions' results ([] for a dry run or when the operator declined).
    """
    prep = prepared if prepared is not None else prepare(opt)
    factor = opt.first_run_speed if first_run else 1.0
    params = first_run_params(prep.params, factor) if factor < 1.0 else prep.params
    backend, T_override = make_backend(factor, prep)
    T = (
        T_override
        if T_override is not None
        else (prep.registration.T_base_body if prep.registration else None)
    )
    if T is None:
        raise RehabError("no T_base_body: give --registration FILE")
    corridor = prep.model.exact_corridor(opt.corridor_k, min_sigma=RUNTIME_MIN_SIGMA_N)
    say(f"connecting to the {opt.robot} ...")
    with backend:
        reading = backend.read()
        if reading.fault:
            raise HardwareError(reading.fault)
        say(
            f"  TCP {np.round(reading.tcp_position, 4).tolist()} m (base), force "
            f"{np.round(reading.wrench[:3], 2).tolist()} N, status {reading.extra or 'ok'}"
        )
        if not opt.dry_run:
            if not (
                opt.assume_yes
                or confirm(ask, "Handle UNLOADED (patient not attached)? Zero the F/T sensor")
            ):
                say("not started")
                return []
            backend.zero_ft_sensor()
            if not (opt.assume_yes or confirm(ask, "Patient's wrist attached and arm relaxed?")):
                say("not started")
                return []
            relaxed_zero(backend, say, DriftConfig(deadband=params.deadband))
            reading = backend.read()
        setup, offset = plan_from_reading(
            prep.exercise,
            prep.limb_length_m,
            corridor,
            params,
            T,
            reading,
            opt.max_start_offset_m,
            opt.max_duration_s,
        )
        if opt.repetitions > 1:
            gap = float(np.linalg.norm(setup.path.goal_position - setup.path.start_position))
            if gap > CLOSED_PATH_TOL_M:
                raise ParameterError(
                    f"--repetitions {opt.repetitions}: the exercise ends {gap * 100:.1f} cm from where it "
                    "starts; repetitions need an out-and-back exercise"
                )
        say(
            f"plan: {prep.exercise.name!r}, mode {params.mode.name}, limb {prep.limb_length_m:.3f} m, "
            f"path {setup.path.length() * 100:.1f} cm, start offset {offset * 1000:.1f} mm, "
            f"speed factor {factor:g}{' (first run)' if factor < 1.0 else ''}, {opt.repetitions} repetition(s)"
        )
        say("  first commands (base frame, not sent):")
        for line in _fmt_twists(
            preview_commands(setup, reading, opt.preview_steps, float(backend.period))
        ):
            say(line)
        if opt.dry_run:
            say("dry run: nothing was sent to the robot")
            return []
        if not (
            opt.assume_yes or confirm(ask, "START MOTION now? The e-stop must be within reach.")
        ):
            say("not started")
            return []
        sink = open_sink(params) if open_sink is not None else None
        return _repetitions(backend, setup, opt.repetitions, params, sink, say, hook, should_stop)


def _repetitions(
    backend: Any,
    setup: SessionSetup,
    n: int,
    params: ControllerParams,
    sink: LogSink | None,
    say: Say,
    hook: StepHook | None = None,
    should_stop: StopPoll | None = None,
) -> list[SessionResult]:
    results: list[SessionResult] = []
    monitor = DriftMonitor(DriftConfig(deadband=params.deadband)).zeroed(
        float(backend.read().stamp)
    )
    for rep in range(n):
        if rep > 0:
            a = assess_rest(rest_forces(backend), monitor.config)
            monitor = monitor.update(float(backend.read().stamp), a)
            say(f"  before repetition {rep + 1}: {a.message}")
            if a.advice == "fault" or monitor.advice() == "fault":
                raise HardwareError(f"F/T drift: {a.message}")
            if a.advice == "rezero" or monitor.advice() == "rezero":
                backend.zero_ft_sensor()
                monitor = monitor.zeroed(float(backend.read().stamp))
                say("  re-zeroed with the arm relaxed")
        result = start_motion(backend, setup, sink, should_stop, hook)
        results.append(result)
        say(
            f"repetition {rep + 1}: {result.outcome}{': ' + result.halt_reason if result.halt_reason else ''} "
            f"({result.duration_s:.1f} s, {result.overruns} overruns)"
        )
        if result.outcome != "completed":
            break
    return results
