"""The approach to the start pose that opens every exercise (docs/control.md, "Start of an exercise").

The step's command carries the reference *velocity* (the path secant) plus the orthogonal
admittance; with ``k_restore = 0`` (the paper's controller) nothing pulls the TCP back onto the
path, so an offset present when an exercise starts stays for the whole exercise. Repetitions
start one after the other where the last one ended: each repetition's final offset became the
next one's initial offset and the deviation grew with the number of repetitions (0.3, 0.7, 1.0 cm
over three passive shoulder rotations). So an exercise starts with the phase held at ``s_start``
while the TCP is brought to the reference start pose, slowly, with every halt check of the step
still active; then the path begins.

==================  ==========================================================  =========
code                meaning                                                     unit
==================  ==========================================================  =========
``START_TOL_M``     position error at which the approach is over                 m
``START_TOL_RAD``   orientation error at which the approach is over              rad
``APPROACH_GAIN``   proportional gain of the approach, ``v = k (p(s0) - p)``     1/s
``APPROACH_SPEED``  speed cap of the approach                                    m/s
==================  ==========================================================  =========
"""

from __future__ import annotations

from rehablfd.control.law import clip_norm, rate_limit, rotvec_between
from rehablfd.control.params import ControllerParams
from rehablfd.control.types import ControllerState, Quat, Vec3

#: the approach ends within 1 mm of the start (the first repetition is placed within ≈ 0.8 mm)
START_TOL_M = 1e-3
#: ... and within 1° of the start orientation
START_TOL_RAD = 0.0175
#: approach gain [1/s]: a 1 cm offset closes in ≈ 1 s
APPROACH_GAIN = 5.0
#: approach speed cap [m/s]: 2 cm/s, a slow move with the patient attached
APPROACH_SPEED = 0.02


def approach_done(position_error: float, orientation_error: float) -> bool:
    """Whether the TCP is at the start pose (within :data:`START_TOL_M`, :data:`START_TOL_RAD`)."""
    return position_error <= START_TOL_M and orientation_error <= START_TOL_RAD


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
