"""One simulated session: an exercise, a simulated patient, a scenario, the 500 Hz runtime.

:func:`simulate` (``simulate_session`` takes the same settings by name) is the whole pipeline of
``rehab simulate``; its plan is the robot's (:mod:`rehablfd.session.plan`)::

    SimulationSpec ──► simulation_plan: controller parameters, path scaled to the patient's limb
                       length (body frame), repetitions, duration limit
    backends.factory.sim_world (MuJoCo UR5e + seated patient) ──► registration T_base_body
    scenario ──► the patient's behaviour
    session.run.run_repetitions(make_backend("mujoco", world), setup, hook=Recorder)
    hook: behaviour context (u_t in the world, progress, repetition) + ground truth at 50 Hz
    ──► SimulatedSession(result, ground_truth, summary)

The summary's keys are documented in docs/experiments.md and computed in
:mod:`rehablfd.experiments.metrics`. Ground truth (the patient's true wrist in the true body
frame, the joint angles) is what the paper measured with OptiTrack; the controller never sees it.

``registration=False`` is the "no wrist camera" baseline: the robot grasps the wrist where it is
and assumes the patient sits upright and facing forward (trunk yaw and lean 0) whatever the real
posture, so the exercise is replayed rotated about its start point.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rehablfd.backends.factory import make_backend, sim_world
from rehablfd.backends.faults import FaultyFtBackend, SensorFault
from rehablfd.control.modes import mode_from_name
from rehablfd.control.params import ControllerParams
from rehablfd.errors import ParameterError
from rehablfd.experiments import kinematics
from rehablfd.experiments.placement import (
    PatientSetup,
    auto_placement,
    check_placement,
    place,
    placement_summary,
    registrations,
    with_holds,
)
from rehablfd.experiments.recording import GROUND_TRUTH_EVERY, Recorder, merge_results
from rehablfd.experiments.scenarios import (
    ASSISTED_EFFORT_N,
    RESISTIVE_EFFORT_RANGE_N,
    ScenarioContext,
    get_scenario,
)
from rehablfd.learning.corridor import ForceCorridor
from rehablfd.learning.exercise import Exercise, load_exercise
from rehablfd.learning.force_model import ForceModel
from rehablfd.learning.reference import ReferencePath
from rehablfd.patients.rom import RangeOfMotion
from rehablfd.runtime import LogSink, SessionResult, SessionSetup, StopPoll
from rehablfd.session import plan
from rehablfd.session.run import run_repetitions

Array = NDArray[np.float64]

#: a wrench repeated exactly for this long is a frozen sensor (the simulated F/T has 0.8 N noise) [s]
FROZEN_FT_AFTER_S = 0.05


@dataclass
class SimulatedSession:
    """What :func:`simulate_session` returns.

    Attributes
    ----------
    result : the runtime's :class:`~rehablfd.runtime.SessionResult` (all repetitions merged:
        ``log`` arrays concatenated, ``events`` in order).
    summary : the ``summary.json`` dict (docs/experiments.md).
    ground_truth : arrays at 50 Hz — ``t`` (n,) [s], ``wrist_body`` (n, 3) [m] true wrist in the
        true body frame, ``tcp_body`` (n, 3) [m] the TCP in the true body frame, ``progress``
        (n,), ``repetition`` (n,), and one (n,) [deg] array per joint angle.
    path : the reference the controller followed (registered body frame).
    demo_positions : the demonstration's wrist path at the demonstrator's limb length [m].
    params : the controller parameters used.
    repetition_results : one :class:`SessionResult` per repetition.
    fault_onset_stamp : stamp [s] of the first reading an injected ``sensor_fault`` corrupted
        (None: no fault, or it never began).
    """

    result: SessionResult
    summary: dict[str, Any]
    ground_truth: dict[str, Array]
    path: ReferencePath
    demo_positions: Array
    params: ControllerParams
    repetition_results: list[SessionResult]
    fault_onset_stamp: float | None = None


@dataclass(frozen=True)
class SimulationSpec:
    """What one simulated session runs (the settings of :func:`simulate`).

    Attributes
    ----------
    mode : ``passive``, ``assisted`` or ``resistive`` (paper §III-C-2).
    limb_length : the patient's shoulder→wrist length L [m]; the path is scaled to it.
    trunk_yaw_deg, trunk_lean_deg : the patient's posture [deg].
    scenario : a name of :data:`rehablfd.experiments.scenarios.SCENARIOS`.
    seed : seed of the patient (tremor) and the F/T sensor noise.
    corridor : GMR force model or corridor (None: no corridor supervision; the 50 N limit and
        the tunnel still apply).
    corridor_k : corridor half-width [σ] when ``corridor`` is a :class:`ForceModel`.
    registration : ``True``: the true ``T_base_body`` and limb length; ``"camera"``: both estimated
        by the simulated wrist camera (:func:`rehablfd.sim.cameras.wrist.register.register_for_exercise`:
        4 views of the standard posture for the limb length, 4 of the start posture for the body
        frame and the handle), the path scaled to the estimated limb length, and the registration
        errors added to the summary; ``False``: assume an upright patient facing forward.
    scaled : scale the path to ``limb_length`` (False: the unscaled baseline of §IV-A-2).
    repetitions : repetitions of the exercise (default: the scenario's); needs a closed path.
    max_duration_s : time limit per repetition [s] (default: 4× the nominal duration + 5 s,
        :func:`rehablfd.session.plan.duration_limit_s`).
    main_joint : the joint whose ROM is reported (default: from the exercise's name).
    behaviour : a patient behaviour to use instead of the scenario's (experiments).
    joint_holds : patient joints strapped at an angle [deg], before the arm settles (None: where the
        relaxed arm settles at the start; :func:`~rehablfd.experiments.placement.place`) by a spring of
        :data:`~rehablfd.experiments.placement.JOINT_HOLD_STIFFNESS` (free play
        ±:data:`~rehablfd.experiments.placement.JOINT_HOLD_DEG`, 0) — a posture instruction, e.g.
        ``{"shoulder_abduction": 0}`` for the elbow kept at the side during shoulder rotation (the
        clinical set-up; it removes the elbow's swivel about the shoulder–wrist line, which the
        wrist pose leaves free).
    settled_registration : register the shoulder where it has settled with the robot holding the
        wrist at the start (the girdle sags), instead of its rest position in the trunk.
    sensor_fault : an F/T fault injected at the backend boundary
        (:class:`~rehablfd.backends.faults.FaultyFtBackend`; the fault matrix).
    rom : the simulated patient's range of motion (:class:`~rehablfd.patients.rom.RangeOfMotion`,
        ``--rom``), which its shoulder and elbow enforce as soft stops (None: normal adult ranges).
    placement : where the robot stands: ``fixed`` (the built-in base pose,
        :class:`~rehablfd.sim.scene.SimConfig`) or ``auto`` (the base whose IK reaches the whole
        path with the largest margin, :func:`rehablfd.sim.reach.choose_base`; refused in one line
        when none does).
    params : controller settings: ``alpha`` (passive speed, default 0.5), ``eps``, ``eps_min``,
        ``gamma``, or any :class:`~rehablfd.control.params.ControllerParams` field (``a_stiff``,
        ``k_restore``, ...).
    """

    mode: str = "passive"
    limb_length: float = 0.61
    trunk_yaw_deg: float = 0.0
    trunk_lean_deg: float = 0.0
    scenario: str = "nominal"
    seed: int = 0
    corridor: ForceCorridor | ForceModel | None = None
    corridor_k: float = 5.0
    registration: bool | str = True
    scaled: bool = True
    repetitions: int | None = None
    max_duration_s: float | None = None
    main_joint: str | None = None
    behaviour: Any = None
    joint_holds: Mapping[str, float | None] | None = None
    settled_registration: bool = False
    sensor_fault: SensorFault | None = None
    rom: RangeOfMotion | None = None
    params: Mapping[str, Any] = field(default_factory=dict)
    placement: str = "fixed"

    @classmethod
    def from_settings(cls, **settings: Any) -> SimulationSpec:
        """A spec from keyword settings: the fields by name, any other name a controller setting
        (``params``)."""
        names = {f.name for f in fields(cls)} - {"params"}
        own = {k: v for k, v in settings.items() if k in names}
        return cls(**own, params={k: v for k, v in settings.items() if k not in names})


def _load(exercise: Exercise | str | Path) -> Exercise:
    if isinstance(exercise, Exercise):
        return exercise
    return load_exercise(exercise)


def scenario_effort_n(params: ControllerParams) -> float:
    """The tangential effort [N] the scenarios' simulated patient pushes with in ``params``' mode
    (assisted: :data:`ASSISTED_EFFORT_N`; resistive: the middle of :data:`RESISTIVE_EFFORT_RANGE_N`)."""
    return ASSISTED_EFFORT_N if params.mode.gamma >= 0.02 else sum(RESISTIVE_EFFORT_RANGE_N) / 2.0


def nominal_kappa(params: ControllerParams) -> float:
    """Expected pace factor κ of the scenario's patient (passive: α; active: ε + γ (F − deadband))."""
    return plan.nominal_kappa(params, scenario_effort_n(params))


def simulate_session(
    exercise: Exercise | str | Path,
    *,
    sink: LogSink | None = None,
    should_stop: StopPoll | None = None,
    **settings: Any,
) -> SimulatedSession:
    """:func:`simulate` with the spec's settings given by name (:meth:`SimulationSpec.from_settings`)."""
    return simulate(
        exercise, SimulationSpec.from_settings(**settings), sink=sink, should_stop=should_stop
    )


@dataclass(frozen=True, eq=False)
class SimulationPlan:
    """What :func:`simulate` derives from a spec before the world is built (:func:`simulation_plan`)."""

    repetitions: int
    params: ControllerParams
    path: ReferencePath
    joint: str | None
    nominal_s: float
    limit_s: float


def simulation_plan(ex: Exercise, spec: SimulationSpec) -> SimulationPlan:
    """The repetitions, controller parameters, reference path, main joint, nominal duration [s] and
    duration limit [s] of ``spec`` for ``ex`` (:mod:`rehablfd.session.plan`); refuses before any work."""
    scen = get_scenario(spec.scenario)
    reps = scen.repetitions if spec.repetitions is None else int(spec.repetitions)
    if reps < 1:
        raise ParameterError(f"repetitions: expected >= 1, got {reps}")
    params = plan.build_params(spec.mode, plan.controller_tau(ex), spec.params)
    path = plan.reference_path(ex, spec.limb_length, spec.scaled)
    plan.check_repetitions(path, reps)
    joint = spec.main_joint or kinematics.main_joint_for(ex.name)
    if spec.behaviour is None:
        scen.check_offered(joint, spec.joint_holds or {}, mode_from_name(spec.mode).name)
    nominal_s = plan.controller_tau(ex) / nominal_kappa(
        params
    )  # the demonstration's duration at pace κ
    limit_s = (
        spec.max_duration_s if spec.max_duration_s is not None else plan.duration_limit_s(nominal_s)
    )
    return SimulationPlan(reps, params, path, joint, nominal_s, limit_s)


def _register(
    world: Any, ex: Exercise, spec: SimulationSpec, path: ReferencePath
) -> tuple[Array, Array, ReferencePath, dict[str, float]]:
    """``(T_base_body true, T_base_body used, the path, the camera's errors)`` of the patient
    placed relaxed at the path's start; with the camera, the path is rescaled to its limb length."""
    start = path.sample(path.s_start)
    place(world, np.asarray(world.T_base_body, dtype=float), start)
    if spec.registration == "camera":
        from rehablfd.sim.cameras.wrist.register import register_for_exercise, registration_errors

        # the limb length in the standard posture, then the body frame and the handle at the start
        # (docs/registration.md); the world is left in the start posture
        cam = register_for_exercise(
            world, start.position, start.quaternion, views=4, seed=spec.seed
        )
        T_true, _ = registrations(world, True, start.position, spec.settled_registration)
        path = plan.reference_path(
            ex, float(cam.limb_length_m), spec.scaled
        )  # the *estimated* limb length
        return (
            T_true,
            np.asarray(cam.T_base_body, dtype=float),
            path,
            registration_errors(world, cam),
        )
    if isinstance(spec.registration, bool):
        T_true, T_reg = registrations(
            world, spec.registration, start.position, spec.settled_registration
        )
        return T_true, T_reg, path, {}
    raise ParameterError(
        f"registration: expected true, false or 'camera', got {spec.registration!r}"
    )


def simulate(
    exercise: Exercise | str | Path,
    spec: SimulationSpec,
    *,
    sink: LogSink | None = None,
    should_stop: StopPoll | None = None,
) -> SimulatedSession:
    """Run one exercise on the simulated UR5e with a simulated patient.

    Parameters
    ----------
    exercise : an :class:`Exercise` or the path of an exercise JSON file.
    spec : what to run (:class:`SimulationSpec`).
    sink : where the runtime writes the log incrementally (e.g. a session-store writer).
    should_stop : polled every step (:data:`rehablfd.runtime.StopPoll`); a stop ends the session
        through the runtime's stop path (``backend.stop()``, outcome ``aborted``) and skips the
        remaining repetitions (the web app's stop button).

    Raises
    ------
    ParameterError
        Unknown scenario, mode or parameter; an unreachable start pose; repetitions of an open path.
    """
    ex = _load(exercise)
    p = simulation_plan(ex, spec)
    check_placement(spec.placement)

    def world_with(**robot_base: Any) -> Any:
        return sim_world(
            spec.limb_length,
            PatientSetup().arm,
            spec.trunk_yaw_deg,
            spec.trunk_lean_deg,
            spec.seed,
            rom=spec.rom,
            **robot_base,
        )

    world = world_with()
    chosen = None
    if spec.placement == "auto":
        # the search reads the seated patient from the fixed world; the patient does not move with
        # the robot, so its body frame is the same in the world rebuilt at the chosen base
        chosen = auto_placement(world, ex.name, p.path.positions, p.path.quaternions)
        world = world_with(base_position=chosen.position, base_yaw_deg=chosen.yaw_deg)
    run_corridor = plan.corridor_from(spec.corridor, spec.corridor_k)
    ctx = _scenario_context(
        spec.mode,
        p.nominal_s,
        p.joint,
        p.path,
        spec.limb_length,
        spec.seed,
        frozenset(spec.joint_holds or {}),
        run_corridor,
    )
    patient_behaviour = (
        spec.behaviour if spec.behaviour is not None else get_scenario(spec.scenario).behaviour(ctx)
    )
    # register the seated patient (arm relaxed at the start pose), then place the robot there
    T_true, T_reg, path, camera_errors = _register(world, ex, spec, p.path)
    straps = place(world, T_reg, path.sample(path.s_start), holds=spec.joint_holds)
    world.set_behaviour(with_holds(patient_behaviour, straps))
    backend = make_backend("mujoco", world=world, sensor_fault=spec.sensor_fault)
    T_world_base = np.asarray(world.T_world_base, dtype=float)
    recorder = Recorder(
        world, T_world_base @ T_true, (T_world_base @ T_reg)[:3, :3], GROUND_TRUTH_EVERY
    )
    setup = SessionSetup(
        path=path,
        corridor=run_corridor,
        params=p.params,
        T_base_body=T_reg,
        max_duration_s=p.limit_s,
        frozen_ft_after_s=FROZEN_FT_AFTER_S,
    )
    with backend:
        results = run_repetitions(
            backend,
            setup,
            p.repetitions,
            sink=sink,
            hook=recorder,
            should_stop=should_stop,
            before=lambda rep: setattr(recorder, "repetition", rep),
        )
    merged = merge_results(results)
    gt = recorder.arrays()
    demo = ex.dmp.rollout(ex.dmp.limb_length).positions
    summary = _summary(ex, spec, p, merged, gt, path, demo, results, camera_errors)
    summary.update(placement_summary(world, spec.placement, chosen))
    onset = backend.onset_stamp if isinstance(backend, FaultyFtBackend) else None
    return SimulatedSession(merged, summary, gt, path, demo, p.params, results, onset)


def _summary(
    ex: Exercise,
    spec: SimulationSpec,
    p: SimulationPlan,
    merged: SessionResult,
    gt: dict[str, Array],
    path: ReferencePath,
    demo: Array,
    results: list[SessionResult],
    camera_errors: dict[str, float],
) -> dict[str, Any]:
    from rehablfd.experiments.metrics import session_summary

    summary = session_summary(
        merged,
        gt,
        path,
        demo,
        limb_length=spec.limb_length,
        demo_limb_length=ex.dmp.limb_length,
        main_joint=p.joint,
        side=1.0,
        repetition_results=results,
    )
    reg = spec.registration
    summary.update(
        {
            "exercise": ex.name,
            "mode": p.params.mode.name,
            "scenario": spec.scenario,
            "limb_length_m": float(spec.limb_length),
            "trunk_yaw_deg": float(spec.trunk_yaw_deg),
            "trunk_lean_deg": float(spec.trunk_lean_deg),
            "seed": int(spec.seed),
            "registration": reg if isinstance(reg, str) else bool(reg),
            "scaled": bool(spec.scaled),
            "backend": "mujoco",
            "corridor": spec.corridor is not None,
            **camera_errors,
        }
    )
    return summary


def _scenario_context(
    mode: str,
    nominal_s: float,
    joint: str | None,
    path: ReferencePath,
    limb_length: float,
    seed: int,
    held: frozenset[str],
    corridor: Any,
) -> ScenarioContext:
    main = joint or "elbow_flexion"
    angles = kinematics.joint_angle_deg(main, path.positions, limb_length)
    a0 = float(angles[0])
    far = float(angles[int(np.argmax(np.abs(angles - a0)))])
    s0, s1 = path.s_start, path.s_end

    def at(progress: float) -> tuple[float, float]:  # progress = ln(s0/s) / ln(s0/s1)
        lo, hi = corridor.limits(s0 * (s1 / s0) ** min(max(progress, 0.0), 1.0))
        return float(lo), float(hi)

    return ScenarioContext(
        mode=mode_from_name(mode).name,
        nominal_duration_s=nominal_s,
        main_joint=main,
        lever_arm_m=kinematics.lever_arm(main, limb_length),
        motion_sign=1.0 if far >= a0 else -1.0,
        main_joint_range_deg=(a0, far),
        seed=seed,
        held_joints=held,
        corridor=at if corridor is not None else None,
    )
