"""Stage 5 of the step: the command towards the reference at the new phase.

The reference velocity is the exact secant ``(p(s_new) - p(s))/dt`` of the path over the step
(so a perfectly tracking robot stays on the path and a reversal retraces it), plus the wall
``v_wall = A_stiff f_o`` (eq. 5) and the optional restoring term, plus orientation feed-forward
and tracking; then the speed caps and the acceleration limits (docs/control.md).
"""

from __future__ import annotations

import math

from rehablfd.control.law import clip_norm, rate_limit, rotvec_between
from rehablfd.control.params import ControllerParams
from rehablfd.control.types import ZERO3, ControllerState, Quat, Vec3
from rehablfd.learning.reference import ReferencePath

#: a shortened phase step aims this fraction below the speed cap (the secant is not linear in s)
SPEED_MARGIN = 0.999


def sample_within_speed(
    path: ReferencePath,
    state: ControllerState,
    s_new: float,
    s_dot_new: float,
    v_cap: float,
    dt: float,
) -> tuple[float, float, list[float], list[float], list[float]]:
    """Sample the path at ``s_new``; if the secant ``‖p(s_new) - p(s)‖/dt`` exceeds the path-speed
    cap (the planner capped ``‖dp/ds‖ |ṡ|`` with the derivative at ``s``, which differs slightly
    over the step), shorten the phase step in proportion and sample again, so that the final
    speed clip never cuts the path velocity and the TCP stays on the path.

    Returns ``(s_new, s_dot_new, position, quaternion, dp_ds)`` at the (possibly shortened) phase.
    """
    sample = path.sample(s_new)
    p1 = sample.position.tolist()
    ref = state.ref_position
    dx, dy, dz = p1[0] - ref[0], p1[1] - ref[1], p1[2] - ref[2]
    speed = math.sqrt(dx * dx + dy * dy + dz * dz) / dt
    if speed > v_cap:
        scale = v_cap / speed * SPEED_MARGIN
        s_new = state.s + (s_new - state.s) * scale
        s_dot_new = (s_new - state.s) / dt
        sample = path.sample(s_new)
        p1 = sample.position.tolist()
    return s_new, s_dot_new, p1, sample.quaternion.tolist(), sample.dp_ds.tolist()


def twist(
    state: ControllerState,
    params: ControllerParams,
    dt: float,
    p: Vec3,
    q: Quat,
    p1: list[float],
    q1: list[float],
    v_wall: Vec3,
) -> tuple[Vec3, Vec3, Vec3, Vec3]:
    """Commanded twist: path secant + wall + restoring; orientation feed-forward + tracking;
    speed caps; acceleration limits. Returns ``(linear, angular, path velocity, extra)``.

    The wall + restoring term may change by whatever the path's own change leaves of
    ``a_max dt`` this step, so that the path keeps priority (it carries the phase) and the
    orthogonal admittance gets the whole acceleration limit whenever the pace is steady (the
    paper's 318 N·Hz envelope assumes the full 2 m/s²).
    """
    inv_dt = 1.0 / dt
    ref_p, ref_q = state.ref_position, state.ref_quaternion
    v_path = (
        (p1[0] - ref_p[0]) * inv_dt,
        (p1[1] - ref_p[1]) * inv_dt,
        (p1[2] - ref_p[2]) * inv_dt,
    )
    last_path = state.path_velocity
    cx, cy, cz = v_path[0] - last_path[0], v_path[1] - last_path[1], v_path[2] - last_path[2]
    budget = params.a_max * dt - math.sqrt(cx * cx + cy * cy + cz * cz)
    k = params.k_restore
    extra_target = (
        v_wall[0] + k * (ref_p[0] - p[0]),
        v_wall[1] + k * (ref_p[1] - p[1]),
        v_wall[2] + k * (ref_p[2] - p[2]),
    )
    extra, _ = rate_limit(extra_target, state.extra_velocity, max(budget, 0.0))
    linear = (v_path[0] + extra[0], v_path[1] + extra[1], v_path[2] + extra[2])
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
    return linear, angular, v_path, extra


def hold_still(
    state: ControllerState, params: ControllerParams, dt: float
) -> tuple[Vec3, Vec3, Vec3, Vec3]:
    """FINISHED: ramp the twist to zero within the acceleration limits."""
    last = state.last_command
    ll, la = last.linear.tolist(), last.angular.tolist()
    linear, _ = rate_limit(ZERO3, (ll[0], ll[1], ll[2]), params.a_max * dt)
    angular, _ = rate_limit(ZERO3, (la[0], la[1], la[2]), params.alpha_max * dt)
    return linear, angular, ZERO3, ZERO3
