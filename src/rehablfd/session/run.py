"""The flow of a session: plan → backend → the runtime's loop, once per repetition → results.

:func:`run_repetitions` is the loop over repetitions that every flow uses (``rehab run``,
``rehab simulate``, the trunk watch). :func:`run_robot_session` is the operator flow of
``rehab run``: refuse, connect, check, zero, plan, show, confirm, move, and stop on every exit.

Steps of :func:`run_robot_session`, in order (nothing moves before step 7)::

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
    8. between repetitions: back to the pose of the zeroing (the path's start, to 0.1 mm), the
                  force at rest against the one measured there after zeroing (DriftCheck,
                  DriftMonitor) → re-zero, or stop on drift

The backend's context manager and ``run_session`` both stop the robot on every exit path; no
prompt is shown after the first motion command (the watchdog is armed then).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rehablfd.backends.base import Backend, RobotReading
from rehablfd.backends.ur5e.drift import DriftConfig, RestAssessment
from rehablfd.control.params import ControllerParams
from rehablfd.errors import HardwareError, ParameterError, RehabError
from rehablfd.learning.exercise import Exercise
from rehablfd.learning.force_model import ForceModel
from rehablfd.patients.feasibility import check_reference, patient_arm
from rehablfd.patients.rom import RangeOfMotion
from rehablfd.registration.result import Registration
from rehablfd.runtime import (
    LogSink,
    Outcome,
    SessionResult,
    SessionSetup,
    StepHook,
    StopPoll,
    run_session,
)
from rehablfd.session import dialogue as talk
from rehablfd.session.dialogue import Ask, Dialogue, Operator, Say
from rehablfd.session.files import limb_length_of, load_run_files
from rehablfd.session.plan import (
    build_params,
    check_repetitions,
    controller_tau,
    corridor_from,
    first_run_params,
    plan_from_reading,
    preview_commands,
)
from rehablfd.session.rest import DriftCheck, relaxed_zero

Array = NDArray[np.float64]
#: called before each repetition with its index (0-based): None, or the result of a motion it
#: ran (the approach of the rest check), which ends the session unless it completed and is
#: logged as the start of that repetition; raises to stop the session
BeforeRepetition = Callable[[int], "SessionResult | None"]
#: ``(speed_factor, prepared) -> (unconnected backend, T_base_body or None)``
MakeBackend = Callable[[float, "Prepared"], tuple[Any, "Array | None"]]


def run_repetitions(
    backend: Backend,
    setup: SessionSetup,
    repetitions: int,
    *,
    sink: LogSink | None = None,
    hook: StepHook | None = None,
    should_stop: StopPoll | None = None,
    before: BeforeRepetition | None = None,
    after: Callable[[int, SessionResult], None] | None = None,
) -> list[SessionResult]:
    """Run ``setup`` up to ``repetitions`` times back to back on a connected backend; the first
    repetition that does not complete ends the session. Returns one result per repetition run
    (a motion of ``before`` is the start of its repetition's result)."""
    results: list[SessionResult] = []
    for rep in range(repetitions):
        lead = before(rep) if before is not None else None
        if lead is not None and lead.outcome != Outcome.COMPLETED:
            result = lead
        else:
            result = run_session(backend, setup, sink=sink, hook=hook, should_stop=should_stop)
            if lead is not None:
                result = joined(lead, result)
        results.append(result)
        if after is not None:
            after(rep, result)
        if result.outcome != Outcome.COMPLETED:
            break
    return results


def joined(first: SessionResult, then: SessionResult) -> SessionResult:
    """One result of two motions run one after the other (an approach, then the repetition):
    logs, events, steps and overruns together; the outcome, the compute times and the final
    state of ``then``."""
    log = {k: np.concatenate([first.log[k], then.log[k]]) for k in then.log}
    return replace(
        then,
        events=[*first.events, *then.events],
        log=log,
        steps=first.steps + then.steps,
        overruns=first.overruns + then.overruns,
        duration_s=first.duration_s + then.duration_s,
    )


# ---------------------------------------------------------------------------- rehab run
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


def robot_params(
    mode: str, ex: Exercise, alpha: float | None = None, stale_after_s: float | None = None
) -> ControllerParams:
    """The controller's parameters of ``rehab run`` (:func:`~rehablfd.session.plan.build_params`
    with ``--alpha`` and ``--stale-after``)."""
    if alpha is not None and mode.strip().lower() != "passive":
        raise ParameterError(f"--alpha: only the passive mode takes a speed factor, not {mode!r}")
    params = build_params(
        mode, controller_tau(ex), {} if alpha is None else {"alpha": float(alpha)}
    )
    return params if stale_after_s is None else replace(params, stale_after=float(stale_after_s))


def prepare(opt: RunOptions) -> Prepared:
    """Step 1: load and cross-check the files; refuse (RehabError) before touching the robot."""
    files = load_run_files(
        opt.exercise,
        opt.patient_id,
        opt.calibration,
        opt.registration,
        needs_registration=opt.robot == "ur5e",
    )
    reg = files.registration
    limb = limb_length_of(
        opt.limb_length_m, reg
    )  # before the store is opened or the robot contacted
    if opt.repetitions < 1:
        raise ParameterError(f"--repetitions: expected >= 1, got {opt.repetitions}")
    ex = files.exercise
    # the scaled path against the patient's arm, before anything moves (reach, segments, ROM)
    check_reference(
        ex.dmp.reference_path(limb),
        patient_arm(limb, (reg.arm if reg else None) or "right", opt.rom),
    )
    params = robot_params(opt.mode, ex, opt.alpha, opt.stale_after_s)
    return Prepared(ex, files.exercise_sha256, files.model, reg, limb, params)


def run_robot_session(
    opt: RunOptions,
    make_backend: MakeBackend,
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

    Parameters
    ----------
    opt
        the request.
    make_backend
        ``(speed_factor, prepared) -> (backend, T_base_body or None)``; the
        backend is unconnected; ``T_base_body`` overrides the registration (simulation).
    ask, say
        the prompt function (``input``) and the print function.
    prepared
        the result of :func:`prepare` for ``opt`` (computed here when ``None``).
    first_run
        whether this is the patient's first run of this exercise on this robot
        (reduced speed ``opt.first_run_speed``).
    open_sink
        called once, right before the first motion, with the parameters used; returns
        where the runtime logs (a session-store writer). Not called for a dry run.
    hook, should_stop
        passed to every repetition's ``run_session`` (the trunk watch:
        :class:`rehablfd.registration.watch_thread.WatchThread`).

    Returns
    -------
    list of SessionResult
        The repetitions' results ([] for a dry run or when the operator declined).
    """
    prep = prepared if prepared is not None else prepare(opt)
    operator = Operator(ask, say, opt.assume_yes)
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
    corridor = corridor_from(prep.model, opt.corridor_k)
    operator.say(f"connecting to the {opt.robot} ...")
    with backend:
        reading = _connected(backend, operator)
        zeroed = None
        if not opt.dry_run:
            zeroed = _zero_and_attach(backend, operator, params)
            if zeroed is None:
                return []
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
        check_repetitions(setup.path, opt.repetitions, "--repetitions")
        _show_plan(operator, opt, prep, setup, offset, factor, reading, float(backend.period))
        if opt.dry_run:
            operator.say(talk.DRY_RUN_DONE)
            return []
        if not operator.confirm(talk.START_MOTION):
            operator.say(talk.NOT_STARTED)
            return []
        sink = open_sink(params) if open_sink is not None else None
        assert zeroed is not None  # zeroed unless a dry run, which has returned
        check = DriftCheck(
            backend, operator, setup, zeroed, sink=sink, hook=hook, should_stop=should_stop
        )
        return run_repetitions(
            backend,
            setup,
            opt.repetitions,
            sink=sink,
            hook=hook,
            should_stop=should_stop,
            before=check,
            after=lambda rep, r: operator.say(talk.repetition_line(rep, r)),
        )


def _connected(backend: Backend, dialogue: Dialogue) -> RobotReading:
    """Step 2: the first reading of a connected backend, refused when it reports a fault."""
    reading = backend.read()
    if reading.fault:
        raise HardwareError(reading.fault)
    dialogue.say(
        f"  TCP {np.round(reading.tcp_position, 4).tolist()} m (base), force "
        f"{np.round(reading.wrench[:3], 2).tolist()} N, status {reading.extra or 'ok'}"
    )
    return reading


def _zero_and_attach(
    backend: Backend, dialogue: Dialogue, params: ControllerParams
) -> RestAssessment | None:
    """Steps 3–4: zero unloaded, attach, zero relaxed; the rest window after the relaxed zeroing
    (the rest checks' reference), None when the operator declines."""
    if not dialogue.confirm(talk.ZERO_UNLOADED):
        dialogue.say(talk.NOT_STARTED)
        return None
    backend.zero_ft_sensor()
    if not dialogue.confirm(talk.PATIENT_RELAXED):
        dialogue.say(talk.NOT_STARTED)
        return None
    return relaxed_zero(backend, dialogue, DriftConfig(deadband=params.deadband))


def _show_plan(
    dialogue: Dialogue,
    opt: RunOptions,
    prep: Prepared,
    setup: SessionSetup,
    offset: float,
    factor: float,
    reading: RobotReading,
    period: float,
) -> None:
    """Step 6: the plan in one line and the first commands, computed and not sent."""
    dialogue.say(
        f"plan: {prep.exercise.name!r}, mode {setup.params.mode.name}, limb {prep.limb_length_m:.3f} m, "
        f"path {setup.path.length() * 100:.1f} cm, start offset {offset * 1000:.1f} mm, "
        f"speed factor {factor:g}{' (first run)' if factor < 1.0 else ''}, {opt.repetitions} repetition(s)"
    )
    dialogue.say("  first commands (base frame, not sent):")
    for line in talk.twist_table(preview_commands(setup, reading, opt.preview_steps, period)):
        dialogue.say(line)
