"""One simulated session: an exercise, a simulated patient, a scenario, the 500 Hz runtime.

:func:`simulate_session` is the whole pipeline of ``rehab simulate``::

    exercise (DMP) ──► reference path scaled to the patient's limb length (body frame)
    PatientSpec + SimWorld (MuJoCo UR5e + seated patient) ──► registration T_base_body
    scenario ──► the patient's behaviour;  runtime.run_session(MujocoUR5eBackend, setup, hook)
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
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rehablfd.backends.faults import FaultyFtBackend, SensorFault
from rehablfd.control.modes import mode_from_name
from rehablfd.control.params import ControllerParams
from rehablfd.errors import ParameterError
from rehablfd.experiments import kinematics
from rehablfd.experiments.placement import (
    place,
    registrations,
    sim_world,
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
from rehablfd.learning.gmr_corridor import RUNTIME_MIN_SIGMA_N
from rehablfd.learning.reference import ReferencePath
from rehablfd.runtime import LogSink, SessionResult, SessionSetup, StopPoll, run_session

Array = NDArray[np.float64]

#: a repeated exercise must end where it starts (out and back) to within this [m]
CLOSED_PATH_TOL_M = 0.01
#: smallest σ of a run-time corridor [N]: the F/T noise is ≈ 0.8 N per axis (sim.sensor.FtNoise)
MIN_CORRIDOR_SIGMA_N = RUNTIME_MIN_SIGMA_N
#: a wrench repeated exactly for this long is a frozen sensor (the simulated F/T has 0.8 N noise) [s]
FROZEN_FT_AFTER_S = 0.05
_MODE_KEYS = frozenset({"alpha", "eps", "eps_min", "gamma"})


@dataclass(frozen=True)
class PatientSetup:
    """The simulated patient of a session (see :class:`rehablfd.sim.patient.PatientSpec`).

    Attributes
    ----------
    limb_length : shoulder→wrist length L [m].
    trunk_yaw_deg : trunk rotation about the vertical [deg] (paper §IV-A-1: 0, −20, +15).
    trunk_lean_deg : forward lean [deg].
    arm : ``right`` or ``left``.
    seed : seed of the patient's random behaviour and of the F/T sensor noise.
    """

    limb_length: float = 0.61
    trunk_yaw_deg: float = 0.0
    trunk_lean_deg: float = 0.0
    arm: str = "right"
    seed: int = 0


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


def _load(exercise: Exercise | str | Path) -> Exercise:
    if isinstance(exercise, Exercise):
        return exercise
    return load_exercise(exercise)


def corridor_from(corridor: Any, k: float = 5.0) -> Any:
    """The run-time corridor: a model's exact-GMR ``μ ± kσ`` with σ floored at
    :data:`MIN_CORRIDOR_SIGMA_N` (a corridor narrower than the sensor noise would reverse on noise),
    or the corridor given (anything with ``limits(s)``, e.g. a :class:`ForceCorridor`)."""
    if corridor is None or isinstance(corridor, ForceCorridor):
        return corridor
    if isinstance(corridor, ForceModel):
        return corridor.exact_corridor(k, min_sigma=MIN_CORRIDOR_SIGMA_N)
    if callable(getattr(corridor, "limits", None)):
        return corridor
    raise ParameterError(f"corridor: expected a ForceModel or a corridor, got {type(corridor).__name__}")


def build_params(mode: str, tau: float, overrides: dict[str, Any]) -> ControllerParams:
    """Controller parameters for ``mode`` with ``overrides`` (``alpha``, ``eps``, ``eps_min``,
    ``gamma`` go to the mode; any other name must be a :class:`ControllerParams` field)."""
    mode_kw = {k: v for k, v in overrides.items() if k in _MODE_KEYS}
    rest = {k: v for k, v in overrides.items() if k not in _MODE_KEYS}
    fields = set(ControllerParams.__dataclass_fields__)
    unknown = sorted(set(rest) - fields)
    if unknown:
        raise ParameterError(f"unknown controller parameter(s) {unknown}; expected alpha, eps, eps_min, gamma "
                             f"or one of {', '.join(sorted(fields - {'mode', 'tau'}))}")
    if mode.strip().lower() == "passive" and "alpha" not in mode_kw:
        mode_kw["alpha"] = 0.5
    return ControllerParams(mode=mode_from_name(mode, **mode_kw), tau=tau, **rest)


def nominal_kappa(params: ControllerParams) -> float:
    """Expected pace factor κ of the scenario's patient (passive: α; active: ε + γ (F − deadband))."""
    m = params.mode
    if m.gamma == 0.0:
        kappa = m.eps
    else:
        effort = ASSISTED_EFFORT_N if m.gamma >= 0.02 else sum(RESISTIVE_EFFORT_RANGE_N) / 2.0
        kappa = max(m.eps_min, m.eps + m.gamma * max(effort - params.deadband, 0.0))
    return min(kappa, params.kappa_max)


def _path(ex: Exercise, limb_length: float, scaled: bool) -> ReferencePath:
    path = ex.dmp.reference_path(limb_length)
    if scaled:
        return path
    # unscaled baseline: the demonstrator's path (its size), anchored at this patient's start/goal
    return ex.dmp.reference_path(ex.dmp.limb_length, start=path.start_position, goal=path.goal_position)


def _backend(world: Any) -> Any:
    from rehablfd.backends.mujoco_ur5e import MujocoUR5eBackend

    return MujocoUR5eBackend(world)


def simulate_session(
    exercise: Exercise | str | Path,
    *,
    mode: str = "passive",
    limb_length: float = 0.61,
    trunk_yaw_deg: float = 0.0,
    trunk_lean_deg: float = 0.0,
    scenario: str = "nominal",
    seed: int = 0,
    corridor: ForceCorridor | ForceModel | None = None,
    corridor_k: float = 5.0,
    sink: LogSink | None = None,
    registration: bool | str = True,
    scaled: bool = True,
    repetitions: int | None = None,
    max_duration_s: float | None = None,
    main_joint: str | None = None,
    behaviour: Any = None,
    joint_holds: Mapping[str, float | None] | None = None,
    settled_registration: bool = False,
    should_stop: StopPoll | None = None,
    sensor_fault: SensorFault | None = None,
    **param_overrides: Any,
) -> SimulatedSession:
    """Run one exercise on the simulated UR5e with a simulated patient.

    Parameters
    ----------
    exercise : an :class:`Exercise` or the path of an exercise JSON file.
    mode : ``passive``, ``assisted`` or ``resistive`` (paper §III-C-2).
    limb_length : the patient's shoulder→wrist length L [m]; the path is scaled to it.
    trunk_yaw_deg, trunk_lean_deg : the patient's posture [deg].
    scenario : a name of :data:`rehablfd.experiments.scenarios.SCENARIOS`.
    seed : seed of the patient (tremor) and the F/T sensor noise.
    corridor : GMR force model or corridor (None: no corridor supervision; the 50 N limit and
        the tunnel still apply).
    corridor_k : corridor half-width [σ] when ``corridor`` is a :class:`ForceModel`.
    sink : where the runtime writes the log incrementally (e.g. a session-store writer).
    registration : ``True``: the true ``T_base_body`` and limb length; ``"camera"``: both estimated
        by the simulated wrist camera (:func:`rehablfd.sim.cameras.wrist.register.register_for_exercise`:
        4 views of the standard posture for the limb length, 4 of the start posture for the body
        frame and the handle), the path scaled to the estimated limb length, and the registration
        errors added to the summary; ``False``: assume an upright patient facing forward.
    scaled : scale the path to ``limb_length`` (False: the unscaled baseline of §IV-A-2).
    repetitions : repetitions of the exercise (default: the scenario's); needs a closed path.
    max_duration_s : time limit per repetition [s] (default: 4× the nominal duration + 5 s).
    main_joint : the joint whose ROM is reported (default: from the exercise's name).
    behaviour : a patient behaviour to use instead of the scenario's (experiments).
    joint_holds : patient joints strapped at an angle [deg], before the arm settles (None: where the
        relaxed arm settles at the start; :func:`~rehablfd.experiments.placement.place`) by a spring of
        :data:`JOINT_HOLD_STIFFNESS` (free play ±:data:`JOINT_HOLD_DEG`, 0) — a posture
        instruction, e.g. ``{"shoulder_abduction": 0}`` for the elbow kept at the side during
        shoulder rotation (the clinical set-up; it removes the elbow's swivel about the
        shoulder–wrist line, which the wrist pose leaves free).
    settled_registration : register the shoulder where it has settled with the robot holding the
        wrist at the start (the girdle sags), instead of its rest position in the trunk.
    should_stop : polled every step (:data:`rehablfd.runtime.StopPoll`); a stop ends the session
        through the runtime's stop path (``backend.stop()``, outcome ``aborted``) and skips the
        remaining repetitions (the web app's stop button).
    sensor_fault : an F/T fault injected at the backend boundary
        (:class:`~rehablfd.backends.faults.FaultyFtBackend`; the fault matrix).
    **param_overrides : ``alpha`` (passive speed, default 0.5), ``eps``, ``eps_min``, ``gamma``,
        or any :class:`~rehablfd.control.params.ControllerParams` field (``a_stiff``,
        ``k_restore``, ...).

    Raises
    ------
    ParameterError
        Unknown scenario, mode or parameter; an unreachable start pose; repetitions of an open path.
    """
    from rehablfd.experiments.metrics import session_summary

    ex = _load(exercise)
    scen = get_scenario(scenario)
    reps = scen.repetitions if repetitions is None else int(repetitions)
    if reps < 1:
        raise ParameterError(f"repetitions: expected >= 1, got {reps}")
    params = build_params(mode, ex.dmp.tau, param_overrides)
    path = _path(ex, limb_length, scaled)
    if reps > 1 and np.linalg.norm(path.goal_position - path.start_position) > CLOSED_PATH_TOL_M:
        raise ParameterError(f"repetitions: {reps} repetitions need an exercise that ends where it starts "
                             f"(out and back); this one ends {np.linalg.norm(path.goal_position - path.start_position):.3f} m away")
    joint = main_joint or kinematics.main_joint_for(ex.name)
    if behaviour is None:
        scen.check_offered(joint, joint_holds or {}, mode_from_name(mode).name)
    nominal_s = ex.dmp.tau / nominal_kappa(params)  # the demonstration's duration at pace κ
    limit_s = max_duration_s if max_duration_s is not None else 4.0 * nominal_s + 5.0

    patient = PatientSetup(limb_length=limb_length, trunk_yaw_deg=trunk_yaw_deg, trunk_lean_deg=trunk_lean_deg,
                           seed=seed)
    world = sim_world(patient)
    run_corridor = corridor_from(corridor, corridor_k)
    ctx = _scenario_context(mode, nominal_s, joint, path, limb_length, seed, frozenset(joint_holds or {}),
                            run_corridor)
    patient_behaviour = behaviour if behaviour is not None else scen.behaviour(ctx)
    start = path.sample(path.s_start)
    # register the seated patient (arm relaxed at the start pose), then place the robot there
    place(world, np.asarray(world.T_base_body, dtype=float), start)
    camera_errors: dict[str, float] = {}
    if registration == "camera":
        from rehablfd.sim.cameras.wrist.register import register_for_exercise, registration_errors

        # the limb length in the standard posture, then the body frame and the handle at the start
        # (docs/registration.md); the world is left in the start posture
        cam = register_for_exercise(world, start.position, start.quaternion, views=4, seed=seed)
        camera_errors = registration_errors(world, cam)
        T_true, _ = registrations(world, True, start.position, settled_registration)
        T_reg = np.asarray(cam.T_base_body, dtype=float)
        path = _path(ex, float(cam.limb_length_m), scaled)  # scaled to the *estimated* limb length
        start = path.sample(path.s_start)
    elif isinstance(registration, bool):
        T_true, T_reg = registrations(world, registration, start.position, settled_registration)
    else:
        raise ParameterError(f"registration: expected true, false or 'camera', got {registration!r}")
    straps = place(world, T_reg, start, holds=joint_holds)
    world.set_behaviour(with_holds(patient_behaviour, straps))
    backend = _backend(world) if sensor_fault is None else FaultyFtBackend(_backend(world), sensor_fault)
    T_world_base = np.asarray(world.T_world_base, dtype=float)
    recorder = Recorder(world, T_world_base @ T_true, (T_world_base @ T_reg)[:3, :3], GROUND_TRUTH_EVERY)
    setup = SessionSetup(path=path, corridor=run_corridor, params=params, T_base_body=T_reg,
                         max_duration_s=limit_s, frozen_ft_after_s=FROZEN_FT_AFTER_S)
    results: list[SessionResult] = []
    with backend:
        for rep in range(reps):
            recorder.repetition = rep
            r = run_session(backend, setup, sink=sink, hook=recorder, should_stop=should_stop)
            results.append(r)
            if r.outcome != "completed":
                break
    merged = merge_results(results)
    gt = recorder.arrays()
    demo = ex.dmp.rollout(ex.dmp.limb_length).positions
    summary = session_summary(
        merged, gt, path, demo, limb_length=limb_length, demo_limb_length=ex.dmp.limb_length, main_joint=joint,
        side=1.0, repetition_results=results,
    )
    summary.update({
        "exercise": ex.name, "mode": params.mode.name, "scenario": scenario, "limb_length_m": float(limb_length),
        "trunk_yaw_deg": float(trunk_yaw_deg), "trunk_lean_deg": float(trunk_lean_deg), "seed": int(seed),
        "registration": registration if isinstance(registration, str) else bool(registration),
        "scaled": bool(scaled), "backend": "mujoco", "corridor": corridor is not None,
        **camera_errors,
    })
    onset = backend.onset_stamp if isinstance(backend, FaultyFtBackend) else None
    return SimulatedSession(merged, summary, gt, path, demo, params, results, onset)


def _scenario_context(mode: str, nominal_s: float, joint: str | None, path: ReferencePath, limb_length: float,
                      seed: int, held: frozenset[str], corridor: Any) -> ScenarioContext:
    main = joint or "elbow_flexion"
    angles = kinematics.joint_angle_deg(main, path.positions, limb_length)
    a0 = float(angles[0])
    far = float(angles[int(np.argmax(np.abs(angles - a0)))])
    s0, s1 = path.s_start, path.s_end

    def at(progress: float) -> tuple[float, float]:  # progress = ln(s0/s) / ln(s0/s1)
        lo, hi = corridor.limits(s0 * (s1 / s0) ** min(max(progress, 0.0), 1.0))
        return float(lo), float(hi)

    return ScenarioContext(mode=mode_from_name(mode).name, nominal_duration_s=nominal_s, main_joint=main,
                           lever_arm_m=kinematics.lever_arm(main, limb_length),
                           motion_sign=1.0 if far >= a0 else -1.0, main_joint_range_deg=(a0, far), seed=seed,
                           held_joints=held, corridor=at if corridor is not None else None)
