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
   when the force is inside again (with hysteresis); HALT instead of the resume after
   ``max_reversals`` reversals, and after ``stall_after_s`` without progress
   (:func:`~rehablfd.control.supervisor.repetition_policy`).
4. **Pace** - eq. 4 with the demonstration-pace cap, the path-speed cap, the braking envelope
   at the ends and the acceleration limit (``resume_accel`` out of a reversal, until the
   forward pace is back); explicit integration of ``s``.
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

from rehablfd.control.approach import approach_done, approach_step
from rehablfd.control.command import hold_still, sample_within_speed, twist
from rehablfd.control.halting import NAN, NAN3, halt, nan_diagnostics, stay_halted
from rehablfd.control.law import (
    decompose,
    forward_tangent,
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
    repetition_policy,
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
    Quat,
    StepResult,
    Vec3,
    assemble,
)
from rehablfd.learning.reference import ReferencePath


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
        Time since the previous step [s] (the control period, :data:`~rehablfd.control.params.CONTROL_PERIOD_S`).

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
        path_velocity=ZERO3,
        extra_velocity=ZERO3,
        violation_steps=0,
        pace_capped=False,
        holding_at_start=False,
        resuming=False,
        reset_note=f"operator reset (halted for: {state.halt_reason})",
    )


def _number(x: object) -> float:
    """``x`` as a float (NaN when it is not a number), so that numpy scalars of any width work."""
    try:
        return float(x)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        return NAN


def _clock(state: ControllerState, stamp: float, dt: float) -> float:
    """Controller time of this step: ``t + dt``, re-anchored forward to a later stamp (a robot
    clock that runs ahead of the sum of periods, e.g. after an overrun, is not "stale")."""
    t_now = state.t
    if dt > 0.0 and dt - dt == 0.0:
        t_now += dt
    if stamp - stamp == 0.0 and stamp > t_now:
        t_now = stamp
    return t_now


_Checked = tuple[Vec3, Quat, Vec3, float, float, float]


def _check_inputs(
    state: ControllerState,
    measurement: Measurement,
    params: ControllerParams,
    path: ReferencePath,
    dt: float,
    stamp: float,
    t_now: float,
) -> _Checked | str:
    """Stage 1: ``(p, q, f, ‖f‖, position error, orientation error)`` or the reason to halt."""
    p = as_floats(measurement.position, 3)
    q = as_floats(measurement.quaternion, 4)
    f = as_floats(measurement.force, 3)
    torque = measurement.torque
    values = (p, q, f) if torque is None else (p, q, f, as_floats(torque, 3))
    reason = input_fault(stamp, values, dt, state.last_stamp, t_now, params)
    if reason or p is None or q is None or f is None:
        return reason or "malformed measurement"
    s, s_dot = state.s, state.s_dot
    if not (path.s_end <= s <= path.s_start) or s_dot - s_dot != 0.0:
        return f"internal: phase {s!r} / rate {s_dot!r} out of range"
    fx, fy, fz = f
    force_norm = math.sqrt(fx * fx + fy * fy + fz * fz)
    ref_p = state.ref_position
    ex, ey, ez = ref_p[0] - p[0], ref_p[1] - p[1], ref_p[2] - p[2]
    pos_err = math.sqrt(ex * ex + ey * ey + ez * ez)
    qm: Quat = (q[0], q[1], q[2], q[3])
    ang_err = orientation_error(qm, state.ref_quaternion)
    reason = force_fault(force_norm, params) or tunnel_fault(pos_err, ang_err, params)
    if reason:
        return reason
    return (p[0], p[1], p[2]), qm, (fx, fy, fz), force_norm, pos_err, ang_err


def _corridor_limits(corridor: CorridorLike | None, s: float) -> tuple[float, float]:
    if corridor is None:
        return -math.inf, math.inf
    lo, hi = corridor.limits(s)
    return float(lo), float(hi)


def _step(
    state: ControllerState,
    measurement: Measurement,
    params: ControllerParams,
    path: ReferencePath,
    corridor: CorridorLike | None,
    dt_in: float,
) -> StepResult:
    dt, stamp = _number(dt_in), _number(measurement.stamp)
    t_now = _clock(state, stamp, dt)
    if state.mode is Mode.HALTED:
        return stay_halted(state, t_now, stamp, params)
    checked = _check_inputs(state, measurement, params, path, dt, stamp, t_now)
    if isinstance(checked, str):
        return halt(state, t_now, checked, params, as_floats(measurement.force, 3))
    p, q, f, force_norm, pos_err, ang_err = checked

    # stage 2: the law at the current phase (eqs. 1-3)
    u_t = state.tangent
    f_t, f_t_raw, f_o = decompose(f, u_t, params.deadband)
    lower, upper = _corridor_limits(corridor, state.s)
    reason = corridor_fault(lower, upper)
    if reason:
        return halt(state, t_now, reason, params, f)
    if state.approaching:
        if not approach_done(pos_err, ang_err, params.start_tol_m):
            return approach_step(
                state,
                params,
                path,
                dt,
                (t_now, stamp),
                p,
                q,
                (force_norm, pos_err, ang_err),
                (f_t, f_t_raw, f_o),
                (lower, upper),
            )
        state = replace(state, approaching=False, stall_s=0.0)

    # stages 3-4: supervisor and pace
    events: list[Event] = []
    if state.reset_note:
        events.append(Event(t_now, EventKind.RESET, state.reset_note))
    mode, count, holding, s_new, s_dot_new, kappa, capped, resuming = _supervise(
        state, params, path, f_t, force_norm, lower, upper, t_now, dt, events
    )
    block = (state.reversals, state.block_progress, state.stall_s)
    started = any(e.kind is EventKind.REVERSAL_START for e in events)
    where = path.progress(state.s) if started else state.block_progress  # only a reversal needs it
    (reversals, block_at, stall_s), reason = repetition_policy(
        events, mode, holding, kappa, where, block, params, dt
    )
    if reason:
        halted = halt(replace(state, reversals=reversals), t_now, reason, params, f)
        kept = tuple(e for e in events if e.kind is not EventKind.RESUME)
        return replace(halted, events=kept + halted.events)

    # stage 5: the command towards the reference at the new phase
    backwards = mode is Mode.REVERSING and s_dot_new > 0.0  # the reversal's own speed cap
    v_cap = params.reverse_speed if backwards else params.v_max
    s_new, s_dot_new, p1, q1, d1 = sample_within_speed(path, state, s_new, s_dot_new, v_cap, dt)

    tangent1, dpn1 = forward_tangent((d1[0], d1[1], d1[2]), u_t, state.tangent_trust)
    v_wall = wall_velocity(params.a_stiff, f_o, u_t)
    if state.mode is Mode.FINISHED:
        linear, angular, v_path, extra = hold_still(state, params, dt)
    else:
        linear, angular, v_path, extra = twist(state, params, dt, p, q, p1, q1, v_wall)
    check = sum(linear) + sum(angular) + sum(p1) + sum(q1) + s_new + s_dot_new + dpn1
    if check - check != 0.0:
        return halt(state, t_now, "internal: non-finite command or reference", params, f)

    command = Command.fast(linear, angular, params.a_max)
    new_state = assemble(
        ControllerState,
        t=t_now,
        s=s_new,
        s_dot=s_dot_new,
        mode=mode,
        last_command=command,
        halt_reason="",
        last_stamp=stamp,
        ref_position=(p1[0], p1[1], p1[2]),
        ref_quaternion=(q1[0], q1[1], q1[2], q1[3]),
        tangent=tangent1,
        dp_ds_norm=dpn1,
        tangent_trust=state.tangent_trust,
        path_velocity=v_path,
        extra_velocity=extra,
        violation_steps=count,
        pace_capped=capped,
        holding_at_start=holding,
        resuming=resuming,
        reset_note="",
        n_steps=state.n_steps + 1,
        reversals=reversals,
        block_progress=block_at,
        stall_s=stall_s,
        approaching=False,
    )
    diagnostics = assemble(
        Diagnostics,
        phase=state.s,
        f_t=f_t,
        f_t_raw=f_t_raw,
        f_o=f_o,
        u_t=u_t,
        force_norm=force_norm,
        corridor_lower=lower,
        corridor_upper=upper,
        ref_position=state.ref_position,
        ref_quaternion=state.ref_quaternion,
        progress=path.progress(s_new),
        kappa=kappa,
        v_wall=v_wall,
        position_error=pos_err,
        orientation_error=ang_err,
    )
    return assemble(
        StepResult, state=new_state, command=command, events=tuple(events), diagnostics=diagnostics
    )


def _supervise(
    state: ControllerState,
    params: ControllerParams,
    path: ReferencePath,
    f_t: float,
    force_norm: float,
    lower: float,
    upper: float,
    t: float,
    dt: float,
    events: list[Event],
) -> tuple[Mode, int, bool, float, float, float, bool, bool]:
    """Stages 3-4: the corridor machine, then the pace; appends this step's events.

    Returns ``(mode, violation count, holding at start, s_new, s_dot_new, kappa, capped,
    resuming)``; ``resuming``: the resume ramp of :func:`plan_phase` goes on (set by a RESUME,
    cleared once the forward pace is reached or by a new reversal).
    FINISHED stays at the goal (the corridor is no longer consulted: there is no path ahead to
    pause and the command is zero; the hard limits still apply).
    """
    mode: Mode = state.mode
    s_end, s_start = path.s_end, path.s_start
    if mode is Mode.FINISHED:
        return mode, 0, False, state.s, 0.0, 0.0, False, False
    mode, count, holding, new = corridor_transition(
        mode, force_norm, lower, upper, state.violation_steps, state.holding_at_start, params, t, dt
    )
    events.extend(new)
    resuming = mode is Mode.FORWARD and (state.resuming or state.mode is Mode.REVERSING)
    s_new, s_dot_new, kappa, capped, resuming = plan_phase(
        mode,
        holding,
        state.s,
        state.s_dot,
        f_t,
        state.dp_ds_norm,
        s_end,
        s_start,
        params,
        dt,
        resuming,
    )
    if capped and not state.pace_capped:
        detail = f"kappa capped at {params.kappa_max:g} (f_t = {f_t:.1f} N)"
        events.append(Event(t, EventKind.PACE_CAPPED, detail))
    if mode is Mode.REVERSING and not holding and s_new >= s_start:
        holding = True
        detail = "start reached; holding until the force is back inside"
        events.append(Event(t, EventKind.REVERSAL_END, detail))
    if mode is Mode.FORWARD and s_new <= s_end:
        mode = Mode.FINISHED
        events.append(Event(t, EventKind.FINISHED, f"goal phase {s_end:.6g} reached"))
    return mode, count, holding, s_new, s_dot_new, kappa, capped, resuming


def _halt_safely(state: object, dt: object, reason: str, params: object) -> StepResult:
    """Halt even when the state or the parameters themselves are broken."""
    decel = getattr(params, "halt_deceleration", A_MAX_CEILING)
    try:
        if isinstance(state, ControllerState) and isinstance(params, ControllerParams):
            t_now = _clock(state, NAN, _number(dt))
            if state.mode is Mode.HALTED:
                return stay_halted(state, t_now, NAN, params)
            return halt(state, t_now, reason, params)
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
    return StepResult(bare, command, (Event(t, EventKind.HALT, reason),), nan_diagnostics(bare))
