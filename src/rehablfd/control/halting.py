"""Latched halts: the zero command, the HALTED state and its event (docs/control.md)."""

from __future__ import annotations

import math
from dataclasses import replace

from rehablfd.control.law import decompose
from rehablfd.control.params import ControllerParams
from rehablfd.control.types import (
    ZERO3,
    Command,
    ControllerState,
    Diagnostics,
    Event,
    EventKind,
    Mode,
    StepResult,
    Vec3,
)

NAN = float("nan")
NAN3: Vec3 = (NAN, NAN, NAN)


def nan_diagnostics(state: ControllerState, force_norm: float = NAN) -> Diagnostics:
    """Diagnostics of a step that did not evaluate the law: NaN, except the pose at ``state.s``."""
    return Diagnostics(
        phase=state.s,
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


def measured_force_diagnostics(
    state: ControllerState, force: tuple[float, ...] | None, params: ControllerParams
) -> Diagnostics:
    """Diagnostics of a halting step: NaN like :func:`nan_diagnostics`, except the force channels
    (``‖f‖``, ``f_t``, ``f_o`` along the state's tangent, eqs. 2-3) wherever the measured force
    is three finite numbers. The halting sample is the record's most important one: a halt on the
    50 N limit must show the force that caused it."""
    d = nan_diagnostics(state)
    if force is None or len(force) != 3 or not all(math.isfinite(v) for v in force):
        return d
    fx, fy, fz = force
    f_t, f_t_raw, f_o = decompose((fx, fy, fz), state.tangent, params.deadband)
    return replace(
        d, force_norm=math.sqrt(fx * fx + fy * fy + fz * fz), f_t=f_t, f_t_raw=f_t_raw, f_o=f_o
    )


def halt(
    state: ControllerState,
    t: float,
    reason: str,
    params: ControllerParams,
    force: tuple[float, ...] | None = None,
) -> StepResult:
    """Latch HALTED: zero twist, stop as fast as the robot allows, one HALT event. ``force`` is
    this step's measured force [N] (body frame), recorded in the diagnostics when finite."""
    command = Command.zero(params.halt_deceleration)
    new_state = replace(
        state,
        t=t,
        s_dot=0.0,
        mode=Mode.HALTED,
        last_command=command,
        halt_reason=reason,
        path_velocity=ZERO3,
        extra_velocity=ZERO3,
        violation_steps=0,
        pace_capped=False,
        holding_at_start=False,
        resuming=False,
        reset_note="",
        n_steps=state.n_steps + 1,
    )
    event = Event(t, EventKind.HALT, reason)
    return StepResult(
        new_state, command, (event,), measured_force_diagnostics(state, force, params)
    )


def stay_halted(
    state: ControllerState, t: float, stamp: float, params: ControllerParams
) -> StepResult:
    """Already HALTED: zero twist, no event; keep the clock and the last stamp current."""
    last_stamp = state.last_stamp
    if stamp - stamp == 0.0 and stamp > last_stamp:
        last_stamp = stamp
    command = Command.zero(params.halt_deceleration)
    new_state = replace(
        state, t=t, last_stamp=last_stamp, last_command=command, n_steps=state.n_steps + 1
    )
    return StepResult(new_state, command, (), nan_diagnostics(state))
