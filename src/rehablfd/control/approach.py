"""The approach to the start pose that opens every exercise (docs/control.md, "Start of an exercise").

The step's command carries the reference *velocity* (the path secant) plus the orthogonal
admittance; with ``k_restore = 0`` (the paper's controller) nothing pulls the TCP back onto the
path, so an offset present when an exercise starts stays for the whole exercise. Repetitions
start one after the other where the last one ended: each repetition's final offset would become
the next one's initial offset and the deviation grow with the number of repetitions
(docs/reliability.md, "Tunnel over repetitions"). So an exercise starts with the phase held at ``s_start``
while the TCP is brought to the reference start pose, slowly, with every halt check of the step
still active; then the path begins.

==================  ==========================================================  =========
code                meaning                                                     unit
==================  ==========================================================  =========
``START_TOL_M``     default position error at which the approach is over         m
                    (``ControllerParams.start_tol_m``)
``START_TOL_RAD``   orientation error at which the approach is over              rad
``APPROACH_GAIN``   proportional gain of the approach, ``v = k (p(s0) - p)``     1/s
``APPROACH_SPEED``  speed cap of the approach                                    m/s
==================  ==========================================================  =========
"""

from __future__ import annotations

import math
from dataclasses import replace
from typing import TYPE_CHECKING

from rehablfd.control.halting import halt
from rehablfd.control.law import clip_norm, rate_limit, rotvec_between
from rehablfd.control.params import DEFAULT_START_TOL_M, ControllerParams
from rehablfd.control.types import (
    ZERO3,
    Command,
    ControllerState,
    Diagnostics,
    Quat,
    StepResult,
    Vec3,
)

if TYPE_CHECKING:  # pragma: no cover - typing only
    from rehablfd.learning.reference import ReferencePath

#: the approach ends within 1 mm of the start by default (``ControllerParams.start_tol_m``)
START_TOL_M = DEFAULT_START_TOL_M
#: ... and within 1° of the start orientation
START_TOL_RAD = 0.0175
#: approach gain [1/s]: a 1 cm offset closes in ≈ 1 s
APPROACH_GAIN = 5.0
#: approach speed cap [m/s]: 2 cm/s, a slow move with the patient attached
APPROACH_SPEED = 0.02


def approach_done(
    position_error: float, orientation_error: float, tol_m: float = START_TOL_M
) -> bool:
    """Whether the TCP is at the start pose: within ``tol_m`` [m] and :data:`START_TOL_RAD`."""
    return position_error <= tol_m and orientation_error <= START_TOL_RAD


def approach_twist(
    state: ControllerState, params: ControllerParams, dt: float, p: Vec3, q: Quat
) -> tuple[Vec3, Vec3]:
    """Twist towards the reference pose at the state's phase: ``k (p(s) - p)`` capped at
    :data:`APPROACH_SPEED`, orientation by ``k_orient`` capped at ``w_max``, both within the
    acceleration limits relative to the last command. Returns ``(linear, angular)``."""
    ref_p = state.ref_position
    k = APPROACH_GAIN
    target = (k * (ref_p[0] - p[0]), k * (ref_p[1] - p[1]), k * (ref_p[2] - p[2]))
    linear, _ = clip_norm(target, APPROACH_SPEED)
    w = rotvec_between(state.ref_quaternion, q)
    ko = params.k_orient
    angular, _ = clip_norm((ko * w[0], ko * w[1], ko * w[2]), params.w_max)
    ll, la = state.last_command.linear.tolist(), state.last_command.angular.tolist()
    linear, _ = rate_limit(linear, (ll[0], ll[1], ll[2]), params.a_max * dt)
    angular, _ = rate_limit(angular, (la[0], la[1], la[2]), params.alpha_max * dt)
    return linear, angular


def approach_step(
    state: ControllerState,
    params: ControllerParams,
    path: ReferencePath,
    dt: float,
    clock: tuple[float, float],
    p: Vec3,
    q: Quat,
    errors: tuple[float, float, float],
    law: tuple[float, float, Vec3],
    limits: tuple[float, float],
) -> StepResult:
    """One step of the approach (the step has checked the inputs): the phase held, the twist of
    :func:`approach_twist`; a halt "stalled" once it has lasted ``stall_after_s``.

    ``clock`` is ``(t_now, stamp)`` [s], ``errors`` ``(‖f‖ [N], position error [m], orientation
    error [rad])``, ``law`` ``(f_t, f_t_raw, f_o)`` and ``limits`` the corridor at ``s``, for the log.
    """
    t_now, stamp = clock
    force_norm, pos_err, ang_err = errors
    stall = state.stall_s + dt
    if stall >= params.stall_after_s - 1e-12:
        reason = (
            f"stalled: the TCP did not reach the start pose in {params.stall_after_s:g} s "
            f"({pos_err * 100:.1f} cm, {math.degrees(ang_err):.1f} deg away)"
        )
        return halt(state, t_now, reason, params)
    linear, angular = approach_twist(state, params, dt, p, q)
    command = Command.fast(linear, angular, params.a_max)
    new_state = replace(
        state,
        t=t_now,
        last_stamp=stamp,
        last_command=command,
        stall_s=stall,
        n_steps=state.n_steps + 1,
    )
    f_t, f_t_raw, f_o = law
    diagnostics = Diagnostics(
        phase=state.s,
        f_t=f_t,
        f_t_raw=f_t_raw,
        f_o=f_o,
        u_t=state.tangent,
        force_norm=force_norm,
        corridor_lower=limits[0],
        corridor_upper=limits[1],
        ref_position=state.ref_position,
        ref_quaternion=state.ref_quaternion,
        progress=path.progress(state.s),
        kappa=0.0,
        v_wall=ZERO3,
        position_error=pos_err,
        orientation_error=ang_err,
    )
    return StepResult(new_state, command, (), diagnostics)
