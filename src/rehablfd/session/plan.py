"""The plan of a session, one place for the robot and the simulation: the controller's
parameters, the run-time corridor, the reference path, the duration limit, the repetitions'
closed-path check, the start placement and the runtime's set-up.

Pure: no clock, no backend, no file. ``rehab run`` (:mod:`rehablfd.session.run`),
``rehab simulate`` (:func:`rehablfd.experiments.session.simulate_session`) and the simulated trunk
watch (:func:`rehablfd.session.watch.watched_session`) all build their set-up here, so the robot
and the simulation cannot drift apart.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rehablfd.backends.base import RobotReading
from rehablfd.control.modes import mode_from_name
from rehablfd.control.params import ControllerParams
from rehablfd.control.step import CorridorLike, step
from rehablfd.control.types import initial_state
from rehablfd.errors import HardwareError, ParameterError
from rehablfd.geometry import frames
from rehablfd.geometry import quaternion as quat
from rehablfd.learning.corridor import ForceCorridor
from rehablfd.learning.exercise import Exercise
from rehablfd.learning.force_model import ForceModel
from rehablfd.learning.gmr_corridor import RUNTIME_MIN_SIGMA_N
from rehablfd.learning.reference import ReferencePath
from rehablfd.runtime import BodyFrameConverter, SessionSetup

Array = NDArray[np.float64]

#: a repeated exercise must end where it starts (out and back) to within this [m]
CLOSED_PATH_TOL_M = 0.01
#: smallest σ of a run-time corridor [N]: the F/T noise is ≈ 0.8 N per axis (sim.sensor.FtNoise)
MIN_CORRIDOR_SIGMA_N = RUNTIME_MIN_SIGMA_N
#: the duration limit is this many times the nominal duration ...
DURATION_LIMIT_FACTOR = 4.0
#: ... plus this [s]
DURATION_LIMIT_MARGIN_S = 5.0
#: the passive mode's speed factor α when none is given
DEFAULT_ALPHA = 0.5
_MODE_KEYS = frozenset({"alpha", "eps", "eps_min", "gamma"})


# ---------------------------------------------------------------------------- parameters
def controller_tau(ex: Exercise) -> float:
    """The controller's τ [s]: the demonstration's duration (docs/conventions.md). The phase rate
    of :func:`rehablfd.control.law.phase_rate` is ``ṡ = −α_s κ s / τ``, so κ = 1 is the
    demonstration's pace with this τ."""
    return float(ex.dmp.tau)


def build_params(
    mode: str, tau: float, overrides: Mapping[str, Any] | None = None
) -> ControllerParams:
    """Controller parameters for ``mode`` with ``overrides``.

    ``alpha`` (passive only, default :data:`DEFAULT_ALPHA`), ``eps``, ``eps_min`` and ``gamma``
    go to the mode; any other name must be a :class:`ControllerParams` field.

    Raises:
        ParameterError: unknown mode or parameter, a value outside its range.
    """
    given = dict(overrides or {})
    mode_kw = {k: v for k, v in given.items() if k in _MODE_KEYS}
    rest = {k: v for k, v in given.items() if k not in _MODE_KEYS}
    fields = set(ControllerParams.__dataclass_fields__)
    unknown = sorted(set(rest) - fields)
    if unknown:
        raise ParameterError(
            f"unknown controller parameter(s) {unknown}; expected alpha, eps, eps_min, gamma "
            f"or one of {', '.join(sorted(fields - {'mode', 'tau'}))}"
        )
    if mode.strip().lower() == "passive" and "alpha" not in mode_kw:
        mode_kw["alpha"] = DEFAULT_ALPHA
    return ControllerParams(mode=mode_from_name(mode, **mode_kw), tau=tau, **rest)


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


def nominal_kappa(params: ControllerParams, effort_n: float) -> float:
    """The pace factor κ of a patient pushing with ``effort_n`` [N] along the path (passive: ε = α;
    active: ε + γ (F − deadband), at least ε_min), capped at κ_max."""
    m = params.mode
    if m.gamma == 0.0:
        kappa = m.eps
    else:
        kappa = max(m.eps_min, m.eps + m.gamma * max(effort_n - params.deadband, 0.0))
    return min(kappa, params.kappa_max)


def duration_limit_s(nominal_s: float) -> float:
    """The time limit of one repetition [s] for a nominal duration [s]: 4× it plus 5 s."""
    return DURATION_LIMIT_FACTOR * nominal_s + DURATION_LIMIT_MARGIN_S


# ---------------------------------------------------------------------------- corridor and path
def corridor_from(corridor: Any, k: float = 5.0) -> CorridorLike | None:
    """The run-time corridor: a model's exact-GMR ``μ ± kσ`` with σ floored at
    :data:`MIN_CORRIDOR_SIGMA_N` (a corridor narrower than the sensor noise would reverse on noise),
    or the corridor given (anything with ``limits(s)``, e.g. a :class:`ForceCorridor`)."""
    if corridor is None or isinstance(corridor, ForceCorridor):
        return corridor
    if isinstance(corridor, ForceModel):
        return corridor.exact_corridor(k, min_sigma=MIN_CORRIDOR_SIGMA_N)
    if callable(getattr(corridor, "limits", None)):
        return corridor
    raise ParameterError(
        f"corridor: expected a ForceModel or a corridor, got {type(corridor).__name__}"
    )


def reference_path(ex: Exercise, limb_length: float, scaled: bool = True) -> ReferencePath:
    """The exercise's path in the body frame, scaled to ``limb_length`` [m]; unscaled: the
    demonstrator's path (its size) anchored at this patient's start and goal (§IV-A-2's baseline)."""
    path = ex.dmp.reference_path(limb_length)
    if scaled:
        return path
    return ex.dmp.reference_path(
        ex.dmp.limb_length, start=path.start_position, goal=path.goal_position
    )


def check_repetitions(path: ReferencePath, repetitions: int, option: str = "repetitions") -> None:
    """Refuse (ParameterError) fewer than one repetition, or several of a path that does not end
    where it starts within :data:`CLOSED_PATH_TOL_M`. ``option`` names the setting in the message."""
    if repetitions < 1:
        raise ParameterError(f"{option}: expected >= 1, got {repetitions}")
    gap = float(np.linalg.norm(path.goal_position - path.start_position))
    if repetitions > 1 and gap > CLOSED_PATH_TOL_M:
        raise ParameterError(
            f"{option} {repetitions}: the exercise ends {gap * 100:.1f} cm from where it starts; "
            "repetitions need an out-and-back exercise"
        )


# ---------------------------------------------------------------------------- start placement
def start_in_rest_frame(
    T_base_body_rest: Array, T_base_body_used: Array, start: Any
) -> tuple[Array, Array]:
    """Where the TCP goes for a path starting at ``start`` (a path sample, body frame of
    ``T_base_body_used``), as a position and w-x-y-z quaternion in the body frame of
    ``T_base_body_rest`` (a simulated world's own registration: its reset takes those)."""
    T_rest_used = frames.invert(np.asarray(T_base_body_rest, dtype=float)) @ np.asarray(
        T_base_body_used, dtype=float
    )
    p = frames.apply(T_rest_used, start.position)
    q = quat.multiply(quat.from_matrix(T_rest_used[:3, :3]), start.quaternion)
    return p, q


def path_from_handle(
    ex: Exercise,
    limb_length_m: float,
    T_base_body: Array,
    reading: RobotReading,
    max_start_offset_m: float,
) -> tuple[ReferencePath, float]:
    """The exercise scaled to ``limb_length_m``, starting where the handle is.

    The learned path is translated by the offset between the handle and the learned start, and
    its orientations rotated by the handle-to-wrist rotation at the start, so the robot begins
    exactly where it is (no approach move).

    Returns:
        (the path, the start offset [m]).

    Raises:
        HardwareError: the handle is farther than ``max_start_offset_m`` from the start.
    """
    m = BodyFrameConverter(T_base_body).measurement(reading)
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
    return path, offset


def plan_from_reading(
    ex: Exercise,
    limb_length_m: float,
    corridor: CorridorLike | None,
    params: ControllerParams,
    T_base_body: Array,
    reading: RobotReading,
    max_start_offset_m: float,
    max_duration_s: float,
) -> tuple[SessionSetup, float]:
    """The session set-up starting where the handle is (:func:`path_from_handle`);
    returns (set-up, the start offset [m])."""
    path, offset = path_from_handle(ex, limb_length_m, T_base_body, reading, max_start_offset_m)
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
