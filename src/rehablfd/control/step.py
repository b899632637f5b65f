"""The one control step, shared by the MuJoCo backend and the real UR5e (paper §III-C).

``step(state, measurement, params, path, corridor, dt)`` is a pure function: no clock, no I/O,
no simulator. The runtime calls it once per 2 ms period and sends ``result.command``; it logs
``result.events`` and ``result.diagnostics``. The step never raises: any problem, including an
exception inside the reference path or the corridor, ends in HALTED with a reason.

Stages, in order (docs/control.md has the equations and thresholds):

1. **Inputs** - period, shapes, NaN/inf, unit quaternion, stamp order, staleness, hard force
   limit, tunnel (position and orientation distance to the reference at ``s``): any -> HALT.
2. **Law** - forward tangent ``u_t`` (eq. 1), ``f_t`` with deadband and ``f_o`` (eqs. 2-3).
3. **Supervisor** - corridor at ``s``: FORWARD -> REVERSING on a violation, back to FORWARD
   when the force is inside again (with hysteresis).
4. **Pace** - eq. 4 with the demonstration-pace cap, the path-speed cap, the braking envelope
   at the ends and the acceleration limit; explicit integration of ``s``.
5. **Command** - the reference velocity as the exact secant ``(p(s_new) - p(s))/dt`` (so a
   perfectly tracking robot stays on the path however the pace varies, and a reversal retraces
   it), plus ``v_wall`` (eq. 5) and the optional restoring term (own rate limit), plus
   orientation feed-forward and tracking; speed caps, then the acceleration limit.

Notation: see :mod:`rehablfd.control.law` and :mod:`rehablfd.control.supervisor`; the phase
``s`` decreases forward (``ṡ < 0``).

The state caches the reference pose at its phase, so the path is sampled once per step (at the
new phase). Always call ``step`` with the ``path`` given to :func:`initial_state`.
"""

from __future__ import annotations

import math
from dataclasses import replace
from typing import Protocol

from rehablfd.control.law import (
    clip_norm,
    decompose,
    forward_tangent,
    rate_limit,
    rotvec_between,
    wall_velocity,
)
from rehablfd.control.params import A_MAX_CEILING, ControllerParams
from rehablfd.control.supervisor import (
    as_floats,
    corridor_fault,
    corridor_transition,
    force_fault,
    input_fault,
    orientation_error,
    plan_phase,
    tunnel_fault,
)
from rehablfd.control.types import (
    ZERO3,
    Command,
    ControllerState,
    Diagnostics,
    Event,
    EventKind,
    Measurement,
    Mode,
    StepResult,
    Vec3,
)
from rehablfd.learning.reference import ReferencePath

NAN = float("nan")
NAN3: Vec3 = (NAN, NAN, NAN)


class CorridorLike(Protocol):
    """What the supervisor needs from a force corridor (e.g. the GMR ``ForceCorridor``)."""

    def limits(self, s: float) -> tuple[float, float]:
        """``(lower, upper)`` bounds [N] on the force magnitude at phase ``s`` (``μ ∓ kσ``)."""
        ...


def step(
    state: ControllerState,
    measurement: Measurement,
    params: ControllerParams,
    path: ReferencePath,
    corridor: CorridorLike | None,
    dt: float,
) -> StepResult:
    """One 2 ms control step: law, supervisor, limits.

    Parameters
    ----------
    state : ControllerState
        Output state of the previous step (or :func:`initial_state`).
    measurement : Measurement
        Body-frame TCP pose and interaction force, stamped on the backend's clock.
    params : ControllerParams
        Validated gains, thresholds and limits.
    path : ReferencePath
        The reference over the phase (the one the state was initialised with).
    corridor : CorridorLike or None
        Force-magnitude corridor; ``None`` disables the reversal (hard limits stay active).
    dt : float
        Time since the previous step [s] (the control period, 0.002 at 500 Hz).

    Returns
    -------
    StepResult
        Next state, the body-frame twist to send, the events of this step, the diagnostics.
        Never raises.
    """
    try:
        return _step(state, measurement, params, path, corridor, dt)
    except Exception as exc:  # noqa: BLE001 - the real-time step must not raise
        return _halt_safely(state, dt, f"internal error: {type(exc).__name__}: {exc}", params)


def reset_halt(state: ControllerState) -> ControllerState:
    """Explicit operator reset of a latched halt: FORWARD, at rest, at the same phase.

    The next step emits :attr:`EventKind.RESET` and re-checks every halt condition (a TCP still
    outside the tunnel, a force still above the limit halts again at once). A state that is not
    halted is returned unchanged.
    """
    if state.mode is not Mode.HALTED:
        return state
    return replace(
        state,
        mode=Mode.FORWARD,
        s_dot=0.0,
        last_command=Command.zero(A_MAX_CEILING),
        halt_reason="",
        extra_velocity=ZERO3,
        violation_steps=0,
        pace_capped=False,
        holding_at_start=False,
        reset_note=f"operator reset (halted for: {state.halt_reason})",
    )


def _clock(state: ControllerState, stamp: object, dt: object) -> float:
    """Controller time of this step: ``t + dt``, re-anchored forward to a later stamp."""
    t_now = state.t
    if isinstance(dt, (int, float)) and math.isfinite(dt) and dt > 0.0:
        t_now += dt
    if isinstance(stamp, (int, float)) and math.isfinite(stamp) and stamp > t_now:
        t_now = float(stamp)
    return t_now


def _step(
    state: ControllerState,
    measurement: Measurement,
    params: ControllerParams,
    path: ReferencePath,
    corridor: CorridorLike | None,
    dt: float,
) -> StepResult:
    stamp = measurement.stamp
    t_now = _clock(state, stamp, dt)
    if state.mode is Mode.HALTED:
        return _stay_halted(state, t_now, stamp, params)
    p = as_floats(measurement.position, 3)
    q = as_floats(measurement.quaternion, 4)
    f = as_floats(measurement.force, 3)
    fields = {"position": p, "quaternion": q, "force": f}
    if measurement.torque is not None:
        fields["torque"] = as_floats(measurement.torque, 3)
    reason = input_fault(stamp, fields, dt, state.last_stamp, t_now, params)
    if reason or p is None or q is None or f is None:
        return _halt(state, t_now, reason or "malformed measurement", params)
    s = state.s
    s_end, s_start = path.s_end, path.s_start
    if not (s_end <= s <= s_start) or state.s_dot - state.s_dot != 0.0:
        return _halt(
            state, t_now, f"internal: phase {s!r} / rate {state.s_dot!r} out of range", params
        )
    fx, fy, fz = f
    force_norm = math.sqrt(fx * fx + fy * fy + fz * fz)
    ref_p, ref_q = state.ref_position, state.ref_quaternion
    ex, ey, ez = ref_p[0] - p[0], ref_p[1] - p[1], ref_p[2] - p[2]
    pos_err = math.sqrt(ex * ex + ey * ey + ez * ez)
    ang_err = orientation_error((q[0], q[1], q[2], q[3]), ref_q)
    reason = force_fault(force_norm, params) or tunnel_fault(pos_err, ang_err, params)
    if reason:
        return _halt(state, t_now, reason, params, force_norm)

    events: list[Event] = []
    if state.reset_note:
        events.append(Event(t_now, EventKind.RESET, state.reset_note))
    u_t = state.tangent
    f_t, f_t_raw, f_o = decompose((fx, fy, fz), u_t, params.deadband)
    if corridor is None:
        lower, upper = -math.inf, math.inf
    else:
        lo, hi = corridor.limits(s)
        lower, upper = float(lo), float(hi)
        reason = corridor_fault(lower, upper)
        if reason:
            return _halt(state, t_now, reason, params, force_norm)

    mode: Mode = state.mode
    count, holding = state.violation_steps, state.holding_at_start
    if mode is Mode.FORWARD or mode is Mode.REVERSING:
        mode, count, holding, new = corridor_transition(
            mode, force_norm, lower, upper, count, holding, params, t_now
        )
        events.extend(new)
        s_new, s_dot_new, kappa, capped = plan_phase(
            mode, holding, s, state.s_dot, f_t, state.dp_ds_norm, s_end, s_start, params, dt
        )
    else:  # FINISHED: stay at the goal
        s_new, s_dot_new, kappa, capped = s, 0.0, 0.0, False
    if capped and not state.pace_capped:
        events.append(
            Event(
                t_now,
                EventKind.PACE_CAPPED,
                f"kappa capped at {params.kappa_max:g} (f_t = {f_t:.1f} N)",
            )
        )
    if mode is Mode.REVERSING and not holding and s_new >= s_start:
        holding = True
        events.append(
            Event(
                t_now,
                EventKind.REVERSAL_END,
                "start reached; holding until the force is back inside",
            )
        )
    if mode is Mode.FORWARD and s_new <= s_end:
        mode = Mode.FINISHED
        events.append(Event(t_now, EventKind.FINISHED, f"goal phase {s_end:.6g} reached"))

    sample = path.sample(s_new)
    p1 = sample.position.tolist()
    q1 = sample.quaternion.tolist()
    d1 = sample.dp_ds.tolist()
    tangent1, dpn1 = forward_tangent((d1[0], d1[1], d1[2]), u_t)

    v_wall = wall_velocity(params.a_stiff, f_o, u_t)
    if state.mode is Mode.FINISHED:
        linear, angular, extra = _hold_still(state, params, dt)
    else:
        linear, angular, extra = _twist(
            state, params, dt, (p[0], p[1], p[2]), (q[0], q[1], q[2], q[3]), p1, q1, v_wall
        )
    check = sum(linear) + sum(angular) + sum(p1) + sum(q1) + s_new + s_dot_new + dpn1
    if check - check != 0.0:
        return _halt(state, t_now, "internal: non-finite command or reference", params, force_norm)

    new_state = ControllerState(
        t=t_now,
        s=s_new,
        s_dot=s_dot_new,
        mode=mode,
        last_command=Command.make(linear, angular, params.a_max),
        halt_reason="",
        last_stamp=float(stamp),
        ref_position=(p1[0], p1[1], p1[2]),
        ref_quaternion=(q1[0], q1[1], q1[2], q1[3]),
        tangent=tangent1,
        dp_ds_norm=dpn1,
        extra_velocity=extra,
        violation_steps=count,
        pace_capped=capped,
        holding_at_start=holding,
        reset_note="",
        n_steps=state.n_steps + 1,
    )
    diagnostics = Diagnostics(
        f_t=f_t,
        f_t_raw=f_t_raw,
        f_o=f_o,
        u_t=u_t,
        force_norm=force_norm,
        corridor_lower=lower,
        corridor_upper=upper,
        ref_position=ref_p,
        ref_quaternion=ref_q,
        progress=(s_start - s_new) / (s_start - s_end),
        kappa=kappa,
        v_wall=v_wall,
        position_error=pos_err,
        orientation_error=ang_err,
    )
    return StepResult(new_state, new_state.last_command, tuple(events), diagnostics)


def _twist(
    state: ControllerState,
    params: ControllerParams,
    dt: float,
    p: Vec3,
    q: tuple[float, float, float, float],
    p1: list[float],
    q1: list[float],
    v_wall: Vec3,
) -> tuple[Vec3, Vec3, Vec3]:
    """Commanded twist: path secant + wall + restoring; orientation feed-forward + tracking;
    speed caps; acceleration limits. Returns ``(linear, angular, extra)``."""
    inv_dt = 1.0 / dt
    ref_p, ref_q = state.ref_position, state.ref_quaternion
    k = params.k_restore
    extra_target = (
        v_wall[0] + k * (ref_p[0] - p[0]),
        v_wall[1] + k * (ref_p[1] - p[1]),
        v_wall[2] + k * (ref_p[2] - p[2]),
    )
    extra_rate = params.a_max * (1.0 - params.path_accel_share) * dt
    extra, _ = rate_limit(extra_target, state.extra_velocity, extra_rate)
    linear = (
        (p1[0] - ref_p[0]) * inv_dt + extra[0],
        (p1[1] - ref_p[1]) * inv_dt + extra[1],
        (p1[2] - ref_p[2]) * inv_dt + extra[2],
    )
    w_ff = rotvec_between((q1[0], q1[1], q1[2], q1[3]), ref_q)
    w_fb = rotvec_between(ref_q, q)
    ko = params.k_orient
    angular = (
        w_ff[0] * inv_dt + ko * w_fb[0],
        w_ff[1] * inv_dt + ko * w_fb[1],
        w_ff[2] * inv_dt + ko * w_fb[2],
    )
    linear, _ = clip_norm(linear, params.v_max)
    angular, _ = clip_norm(angular, params.w_max)
    last = state.last_command
    ll, la = last.linear.tolist(), last.angular.tolist()
    linear, _ = rate_limit(linear, (ll[0], ll[1], ll[2]), params.a_max * dt)
    angular, _ = rate_limit(angular, (la[0], la[1], la[2]), params.alpha_max * dt)
    return linear, angular, extra


def _hold_still(
    state: ControllerState, params: ControllerParams, dt: float
) -> tuple[Vec3, Vec3, Vec3]:
    """FINISHED: ramp the twist to zero within the acceleration limits."""
    last = state.last_command
    ll, la = last.linear.tolist(), last.angular.tolist()
    linear, _ = rate_limit(ZERO3, (ll[0], ll[1], ll[2]), params.a_max * dt)
    angular, _ = rate_limit(ZERO3, (la[0], la[1], la[2]), params.alpha_max * dt)
    return linear, angular, ZERO3


def _nan_diagnostics(state: ControllerState, force_norm: float = NAN) -> Diagnostics:
    return Diagnostics(
        f_t=NAN,
        f_t_raw=NAN,
        f_o=NAN3,
        u_t=state.tangent,
        force_norm=force_norm,
        corridor_lower=NAN,
        corridor_upper=NAN,
        ref_position=state.ref_position,
        ref_quaternion=state.ref_quaternion,
        progress=NAN,
        kappa=0.0,
        v_wall=NAN3,
        position_error=NAN,
        orientation_error=NAN,
    )


def _halt(
    state: ControllerState, t: float, reason: str, params: ControllerParams, force_norm: float = NAN
) -> StepResult:
    """Latch HALTED: zero twist, stop as fast as the robot allows, one HALT event."""
    command = Command.zero(params.halt_deceleration)
    new_state = replace(
        state,
        t=t,
        s_dot=0.0,
        mode=Mode.HALTED,
        last_command=command,
        halt_reason=reason,
        extra_velocity=ZERO3,
        violation_steps=0,
        pace_capped=False,
        holding_at_start=False,
        reset_note="",
        n_steps=state.n_steps + 1,
    )
    event = Event(t, EventKind.HALT, reason)
    return StepResult(new_state, command, (event,), _nan_diagnostics(state, force_norm))


def _stay_halted(
    state: ControllerState, t: float, stamp: object, params: ControllerParams
) -> StepResult:
    """Already HALTED: zero twist, no event; keep the clock and the last stamp current."""
    last_stamp = state.last_stamp
    if isinstance(stamp, (int, float)) and math.isfinite(stamp) and stamp > last_stamp:
        last_stamp = float(stamp)
    command = Command.zero(params.halt_deceleration)
    new_state = replace(
        state, t=t, last_stamp=last_stamp, last_command=command, n_steps=state.n_steps + 1
    )
    return StepResult(new_state, command, (), _nan_diagnostics(state))


def _halt_safely(state: object, dt: object, reason: str, params: object) -> StepResult:
    """Halt even when the state or the parameters themselves are broken."""
    decel = getattr(params, "halt_deceleration", A_MAX_CEILING)
    try:
        if isinstance(state, ControllerState) and isinstance(params, ControllerParams):
            if state.mode is Mode.HALTED:
                return _stay_halted(state, _clock(state, None, dt), None, params)
            return _halt(state, _clock(state, None, dt), reason, params)
    except Exception as exc:  # noqa: BLE001 - fall through to the minimal halt below
        reason = f"{reason}; halt path failed too ({type(exc).__name__})"
    t = (
        float(getattr(state, "t", NAN))
        if isinstance(getattr(state, "t", None), (int, float))
        else NAN
    )
    command = Command.zero(float(decel) if isinstance(decel, (int, float)) else A_MAX_CEILING)
    bare = ControllerState(
        t=t,
        s=NAN,
        s_dot=0.0,
        mode=Mode.HALTED,
        last_command=command,
        halt_reason=reason,
        last_stamp=-math.inf,
        ref_position=NAN3,
        ref_quaternion=(NAN, NAN, NAN, NAN),
        tangent=NAN3,
        dp_ds_norm=NAN,
    )
    return StepResult(bare, command, (Event(t, EventKind.HALT, reason),), _nan_diagnostics(bare))
