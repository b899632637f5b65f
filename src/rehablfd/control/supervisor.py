"""The safety supervisor (paper §III-C-3, §IV-E): halt conditions, the corridor -> reverse ->
resume machine and the pace planner that keeps the acceleration limit (the final speed and
acceleration limits of the command are applied in :mod:`rehablfd.control.step`).

Pure scalar functions; nothing here raises on well-typed inputs, and the step turns anything
unexpected into a halt. Thresholds and their rationale are in docs/control.md.

Notation (see also :mod:`rehablfd.control.law`):

==================  =========  ============================================================  =====
code                paper      meaning                                                       unit
==================  =========  ============================================================  =====
``force_norm``      ‖f_ex‖     interaction-force magnitude compared with the corridor          N
``lower, upper``    μ ∓ 5σ     GMR corridor at the current phase (eq. 4's s)                   N
``kappa``           –          ``max(ε_min, ε + γ f_t)`` capped at ``κ_max``                    –
``a_phase``         –          phase acceleration allowed by the path-acceleration budget    1/s²
==================  =========  ============================================================  =====
"""

from __future__ import annotations

import math

import numpy as np

from rehablfd.control.law import DP_DS_MIN, demonstration_alpha, phase_rate, progression_factor
from rehablfd.control.params import CONTROL_PERIOD_S, ControllerParams
from rehablfd.control.types import Event, EventKind, Mode, Quat, Vec3

#: names of the measurement's vector fields, in the order :func:`input_fault` receives them
FIELD_NAMES = ("position", "quaternion", "force", "torque")
#: a unit quaternion's norm may differ from 1 by this much before the step halts
QUAT_NORM_TOL = 1e-3
#: below this pace factor κ a force-paced mode is "stalled" (1 % of the demonstration's pace:
#: an assisted patient pushing < 0.25 N beyond the deadband, a resistive one < 2 N)
STALL_KAPPA = 0.01
#: reversals that start within this much progress of each other are "at the same place" (the
#: ``max_reversals`` count): a ROM block reverses at one point, a tremor grazing a narrow corridor
#: anywhere along the path
BLOCK_PROGRESS_TOL = 0.05


def as_floats(x: object, n: int) -> tuple[float, ...] | None:
    """``x`` as a tuple of ``n`` Python floats, or ``None`` if it has another shape/type."""
    try:
        if isinstance(x, np.ndarray):
            if x.shape != (n,):
                return None
            values = x.tolist()
        else:
            values = [float(v) for v in x]  # type: ignore[attr-defined]
            if len(values) != n:
                return None
        return tuple(values)
    except (TypeError, ValueError):
        return None


def input_fault(
    stamp: object,
    values: tuple[tuple[float, ...] | None, ...],
    dt: object,
    last_stamp: float,
    t_now: float,
    params: ControllerParams,
) -> str:
    """The first reason to halt found in the inputs, or ``""``.

    Parameters
    ----------
    stamp : measurement stamp [s].
    values : ``(position, quaternion, force[, torque])`` as float tuples (``None`` = malformed).
    dt : control period [s].
    last_stamp, t_now : previous accepted stamp and this step's controller time [s].

    Checked in order: the period ``dt``; the stamp; malformed and non-finite fields; a non-unit
    quaternion; a stamp that runs backwards; a stale measurement (``t_now - stamp >
    stale_after``). The hard force limit and the tunnel are checked by :func:`force_fault` and
    :func:`tunnel_fault`.
    """
    if not (isinstance(dt, (int, float)) and 0.0 < dt <= params.max_dt):  # NaN fails too
        return f"invalid control period dt={dt!r} s (expected 0 < dt <= {params.max_dt:g} s)"
    if not (isinstance(stamp, (int, float)) and math.isfinite(stamp)):
        return f"non-finite measurement stamp {stamp!r}"
    total = 0.0
    for name, v in zip(FIELD_NAMES, values, strict=False):
        if v is None:
            return f"malformed measurement: {name} has the wrong shape or type"
        total += sum(v)
    if total - total != 0.0:  # NaN or inf somewhere (or an absurd, overflowing value)
        for name, v in zip(FIELD_NAMES, values, strict=False):
            if v is not None and not all(map(math.isfinite, v)):
                return f"non-finite measurement: {name} = {v}"
        return "non-finite measurement: values overflow"
    q = values[1]
    if q is None:  # pragma: no cover - the loop above already returned
        return "malformed measurement: quaternion"
    qn = math.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
    if abs(qn - 1.0) > QUAT_NORM_TOL:
        return f"measured quaternion is not unit (norm {qn:.6g})"
    if stamp < last_stamp:
        return f"measurement stamp went backwards ({stamp:.6f} s < {last_stamp:.6f} s)"
    age = t_now - stamp
    if not age <= params.stale_after:  # a NaN controller clock halts too
        return (
            f"stale measurement: {age * 1e3:.1f} ms old (limit {params.stale_after * 1e3:.1f} ms)"
        )
    return ""


def force_fault(force_norm: float, params: ControllerParams) -> str:
    """Halt reason for the hard force limit, or ``""``."""
    if not force_norm < params.halt_force:  # written so that NaN halts too
        return f"force {force_norm:.1f} N >= hard limit {params.halt_force:g} N"
    return ""


def tunnel_fault(position_error: float, orientation_error: float, params: ControllerParams) -> str:
    """Halt reason when the TCP has left the tunnel around the reference pose, or ``""``."""
    if not position_error <= params.tunnel_radius:  # NaN halts too
        return (
            f"tunnel exit: TCP {position_error * 100:.1f} cm from the path "
            f"(limit {params.tunnel_radius * 100:.1f} cm)"
        )
    if not orientation_error <= params.tunnel_angle:
        return (
            f"tunnel exit: orientation {math.degrees(orientation_error):.1f} deg from the path "
            f"(limit {math.degrees(params.tunnel_angle):.1f} deg)"
        )
    return ""


def corridor_fault(lower: float, upper: float) -> str:
    """Halt reason for corridor limits that cannot be right (NaN, or ``lower > upper``)."""
    if math.isnan(lower) or math.isnan(upper) or lower > upper:
        return f"internal: corridor limits are invalid (lower={lower!r}, upper={upper!r})"
    return ""


def orientation_error(q: Quat, q_ref: Quat) -> float:
    """Angle [rad] between two unit quaternions, ``q`` and ``-q`` alike."""
    d = abs(q[0] * q_ref[0] + q[1] * q_ref[1] + q[2] * q_ref[2] + q[3] * q_ref[3])
    return 2.0 * math.acos(min(1.0, d))


def corridor_transition(
    mode: Mode,
    force_norm: float,
    lower: float,
    upper: float,
    count: int,
    holding: bool,
    params: ControllerParams,
    t: float,
    dt: float = CONTROL_PERIOD_S,
) -> tuple[Mode, int, bool, tuple[Event, ...]]:
    """The corridor -> reverse -> resume machine for one sample (FORWARD or REVERSING only).

    FORWARD: a sample outside the corridor (``‖f‖ > upper``, or also ``< lower`` with
    ``corridor_sides="both"``) emits VIOLATION on the first one; after ``violation_steps``
    consecutive ones the mode becomes REVERSING (REVERSAL_START) in the same step.

    REVERSING: ``count`` counts the steps since the reversal started. Once the reversal has lasted
    ``min_reversal_s`` (or is holding at the start) and ``‖f‖ <= upper - h`` (and ``>= lower + h``
    for both sides), with ``h = min(hysteresis, (upper - lower)/2)`` so the resume band is never
    empty, the reversal ends (REVERSAL_END, unless it already ended at the start) and forward
    motion resumes (RESUME).

    Returns
    -------
    mode, count, holding, events
    """
    both = params.corridor_sides == "both"
    if mode is Mode.FORWARD:
        outside = force_norm > upper or (both and force_norm < lower)
        if not outside:
            return mode, 0, False, ()
        count += 1
        events: tuple[Event, ...] = ()
        if count == 1:
            events = (
                Event(
                    t,
                    EventKind.VIOLATION,
                    f"|f| = {force_norm:.2f} N outside corridor [{lower:.2f}, {upper:.2f}] N",
                ),
            )
        if count >= params.violation_steps:
            events += (Event(t, EventKind.REVERSAL_START, f"after {count} violating sample(s)"),)
            return Mode.REVERSING, 0, False, events
        return mode, count, False, events
    h = params.hysteresis
    if upper - lower < 2.0 * h:
        h = 0.5 * (upper - lower)
    inside = force_norm <= upper - h and (not both or force_norm >= lower + h)
    count += 1
    if not inside or (not holding and count * dt < params.min_reversal_s - 1e-12):
        return mode, count, holding, ()
    detail = (
        f"|f| = {force_norm:.2f} N back inside [{lower:.2f}, {upper:.2f}] N (hysteresis {h:g} N)"
    )
    events = () if holding else (Event(t, EventKind.REVERSAL_END, detail),)
    return Mode.FORWARD, 0, False, events + (Event(t, EventKind.RESUME, detail),)


def plan_phase(
    mode: Mode,
    holding: bool,
    s: float,
    s_dot: float,
    f_t: float,
    dp_ds_norm: float,
    s_end: float,
    s_start: float,
    params: ControllerParams,
    dt: float,
    resuming: bool = False,
) -> tuple[float, float, float, bool, bool]:
    """Next phase and phase rate under eq. 4, the pace cap and the acceleration limit.

    Target rate (FORWARD): ``ṡ* = -α_s κ s / τ`` (eq. 4, ``α_s = -ln s_end``) with
    ``κ = min(κ_max, max(ε_min, ε + γ f_t))`` (the "never faster than the demonstration" cap),
    then ``|ṡ*| ‖dp/ds‖ <= v_max``.
    Target rate (REVERSING): ``ṡ* = +α_s κ_rev s / τ`` with ``|ṡ*| ‖dp/ds‖ <= reverse_speed``;
    0 while holding at the start.
    Both: a braking envelope ``|ṡ*| <= sqrt(2 a_phase d)`` towards the end being approached
    (``d`` its phase distance), so the path speed reaches zero there without a jump.
    The rate then moves towards the target by at most ``a_phase dt``, where
    ``a_phase = path_accel_share a_max / ‖dp/ds‖`` [1/s²] keeps the tangential acceleration
    ``‖dp/ds‖ |s̈|`` within its share of ``a_max`` — also through the change of direction of a
    reversal and its resumption. The phase is integrated explicitly and clamped to
    ``[s_end, s_start]`` (the rate is zeroed at a clamp).

    Resume ramp (FORWARD with ``resuming``, i.e. since a RESUME): the change of the rate towards
    the forward direction (braking the retreat, then speeding up forward) is limited to
    ``a_resume = min(resume_accel, path_accel_share a_max) / ‖dp/ds‖`` instead of ``a_phase``,
    so the patient's limb is not jerked out of the reversal: its inertial reaction ``m a`` is
    what the corridor, calibrated at a steady pace, does not contain. Braking the forward
    motion keeps the full ``a_phase``, and so does braking a retreat that would otherwise run
    into the start. The ramp ends at the first step whose rate is forward and not held back by
    ``a_resume`` (the forward target is reached); the corridor is checked throughout, as always.

    Returns
    -------
    s_new, s_dot_new, kappa, capped, resuming
        ``kappa`` is 0 when not forward; ``capped`` tells whether κ hit ``κ_max``; ``resuming``
        whether the resume ramp goes on at the next step.
    """
    norm = max(DP_DS_MIN, dp_ds_norm)
    alpha_s = demonstration_alpha(s_end)
    a_phase = params.path_accel_share * params.a_max / norm
    kappa = 0.0
    capped = False
    if mode is Mode.FORWARD:
        m = params.mode
        kappa = progression_factor(f_t, m.eps, m.eps_min, m.gamma)
        if kappa > params.kappa_max:
            kappa = params.kappa_max
            capped = True
        target = phase_rate(kappa, s, params.tau, alpha_s)
        floor = -params.v_max / norm
        target = max(target, floor)
        brake = -math.sqrt(2.0 * a_phase * max(s - s_end, 0.0))
        target = max(target, brake)
    elif holding:
        target = 0.0
    else:
        target = -phase_rate(params.reverse_kappa, s, params.tau, alpha_s)
        ceiling = params.reverse_speed / norm
        target = min(target, ceiling)
        brake = math.sqrt(2.0 * a_phase * max(s_start - s, 0.0))
        target = min(target, brake)
    change = a_phase * dt
    forward_change = change  # towards the forward direction (ṡ decreasing)
    ramp = resuming and mode is Mode.FORWARD
    if ramp:
        a_resume = min(params.resume_accel, params.path_accel_share * params.a_max) / norm
        if s_dot > 0.0:  # still retreating: never brake so gently that the start is overrun
            room = s_start - s
            need = s_dot * s_dot / (2.0 * room) if room > 0.0 else a_phase
            a_resume = max(a_resume, min(a_phase, need))
        forward_change = a_resume * dt
    delta = target - s_dot
    held_back = False
    if delta > change:
        delta = change
    elif delta < -forward_change:
        delta = -forward_change
        held_back = True
    s_dot_new = s_dot + delta
    s_new = s + s_dot_new * dt
    if s_new <= s_end:
        s_new, s_dot_new = s_end, 0.0
    elif s_new >= s_start:
        s_new, s_dot_new = s_start, 0.0
    still = ramp and (held_back or s_dot_new > 0.0) and s_new > s_end
    return s_new, s_dot_new, kappa, capped, still


def repetition_policy(
    events: list[Event],
    mode: Mode,
    holding: bool,
    kappa: float,
    progress: float,
    block: tuple[int, float, float],
    params: ControllerParams,
    dt: float,
) -> tuple[tuple[int, float, float], str]:
    """What ends an exercise that no longer progresses: ``((reversals, at, stall_s), reason)``.

    ``reversals`` counts the reversals started at the same place, within
    :data:`BLOCK_PROGRESS_TOL` of progress ``at`` (a reversal elsewhere starts a new count at its
    own ``progress``). Once ``max_reversals`` reversals have started at one place, the RESUME
    that would follow the last one is a halt instead ("path blocked"): the force is back inside
    and the robot has backed off, so the limb is relieved when it stops. ``stall_s`` adds up
    the ``dt`` [s] of consecutive steps that are FORWARD below :data:`STALL_KAPPA` in a
    force-paced mode (γ > 0), or held at the start (the steps' own ``dt``, which varies on a
    robot: a count of steps times the last ``dt`` is not the time stalled); after
    ``stall_after_s`` the reason is "stalled". ``reason`` is empty
    while the exercise goes on.
    """
    reversals, at, stall_s = block
    if any(e.kind is EventKind.REVERSAL_START for e in events):
        if reversals > 0 and abs(progress - at) <= BLOCK_PROGRESS_TOL:
            reversals += 1
        else:
            reversals, at = 1, progress
    if reversals >= params.max_reversals and any(e.kind is EventKind.RESUME for e in events):
        return (reversals, at, 0.0), (
            f"path blocked: {reversals} reversals at {100 * at:.0f} % progress (max_reversals "
            f"{params.max_reversals}); halted with the force back inside the corridor"
        )
    slow = mode is Mode.FORWARD and params.mode.gamma > 0.0 and kappa < STALL_KAPPA
    stalled = slow or (mode is Mode.REVERSING and holding)
    stall_s = stall_s + dt if stalled else 0.0
    if stall_s >= params.stall_after_s - 1e-12:
        what = (
            f"pace below {STALL_KAPPA:g} of the demonstration's"
            if slow
            else "held at the start with the force outside the corridor"
        )
        return (reversals, at, stall_s), f"stalled: {what} for {params.stall_after_s:g} s"
    return (reversals, at, stall_s), ""


def add3(a: Vec3, b: Vec3) -> Vec3:
    """``a + b`` for 3-tuples."""
    return (a[0] + b[0], a[1] + b[1], a[2] + b[2])
