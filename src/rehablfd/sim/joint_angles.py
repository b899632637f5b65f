"""Anatomical joint angles of one arm sample, fast (plain floats).

The definitions are the perception module's (:mod:`rehablfd.perception.limbs`, docs/simulation.md):
with ``u`` the upper-arm and ``f`` the forearm axis in the body frame (a left arm mirrored
``x → −x`` first) and ``n`` the thumb-side direction across the knuckles::

    elbow_flexion      = acos(u · f)
    shoulder_abduction = atan2(u_x, −u_z)   (NaN when hypot(u_x, u_z) < MIN_FRONTAL_PROJECTION)
    shoulder_flexion   = asin(u_y)
    shoulder_rotation  = atan2(f · (u × r0), f · r0),   r0 = unit(y made normal to u)
    forearm_pronation  = atan2((rp × n) · (−f), rp · n), rp = unit(−u made normal to f)

``shoulder_rotation`` and ``forearm_pronation`` are NaN below
:data:`rehablfd.perception.limbs.MIN_FLEXION_FOR_ROTATION_DEG` of elbow flexion.
:func:`rehablfd.perception.limbs.arm_kinematics` is the reference (vectorised over frames, ≈ 1 ms
for one); this computes the same for one sample in a few tens of microseconds, for ground truth
sampled inside the 500 Hz loop. Tests check the two agree (so a change of the definitions in
perception fails tests/sim/test_sim_joint_angles.py until this follows).

The patient's shoulder is a ball joint: :func:`shoulder_coordinates` reads the same angles
(and the arm model's plane of elevation, elevation and axial rotation,
:mod:`rehablfd.patients.arm_model`) from its quaternion, defined wherever the formulas are (the
axial rotation from the humerus's own forward axis, so also with the elbow straight);
:func:`chart_angles_deg` gives the arm model's reported angles of one sample, with the arm model's
rules for where each is undefined. :func:`coordinate_gradient` turns a torque on one coordinate
into the ball's generalised force (straps, spasms, range-of-motion stops).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from rehablfd.patients import arm_model
from rehablfd.perception.limbs import MIN_FLEXION_FOR_ROTATION_DEG, MIN_FRONTAL_PROJECTION

Vec = tuple[float, float, float]
NAN = float("nan")


def _sub(a: Sequence[float], b: Sequence[float]) -> Vec:
    return (a[0] - b[0], a[1] - b[1], a[2] - b[2])


def _dot(a: Vec, b: Vec) -> float:
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def _cross(a: Vec, b: Vec) -> Vec:
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def _unit(a: Vec) -> Vec:
    n = math.sqrt(_dot(a, a))
    if n < 1e-12:
        return (NAN, NAN, NAN)
    return (a[0] / n, a[1] / n, a[2] / n)


def _perp(v: Vec, axis: Vec) -> Vec:
    k = _dot(v, axis)
    return _unit((v[0] - k * axis[0], v[1] - k * axis[1], v[2] - k * axis[2]))


def arm_angles_deg(
    shoulder: Sequence[float],
    elbow: Sequence[float],
    wrist: Sequence[float],
    thumb_side: Sequence[float],
    arm: str,
) -> dict[str, float]:
    """The five angles [deg] from body-frame points [m] and the thumb-side direction ``I − P``
    across the knuckles (any length); ``arm`` is ``'right'`` or ``'left'``."""
    m = -1.0 if arm == "left" else 1.0
    s = (m * shoulder[0], shoulder[1], shoulder[2])
    e = (m * elbow[0], elbow[1], elbow[2])
    w = (m * wrist[0], wrist[1], wrist[2])
    ts = (m * thumb_side[0], thumb_side[1], thumb_side[2])
    u = _unit(_sub(e, s))
    f = _unit(_sub(w, e))
    flex = math.degrees(math.acos(max(-1.0, min(1.0, _dot(u, f)))))
    out = {
        "elbow_flexion": flex,
        "shoulder_abduction": (
            math.degrees(math.atan2(u[0], -u[2]))
            if math.hypot(u[0], u[2]) >= MIN_FRONTAL_PROJECTION
            else NAN
        ),
        "shoulder_flexion": math.degrees(math.asin(max(-1.0, min(1.0, u[1])))),
        "shoulder_rotation": NAN,
        "forearm_pronation": NAN,
    }
    if flex >= MIN_FLEXION_FOR_ROTATION_DEG:
        r0 = _perp((0.0, 1.0, 0.0), u)
        out["shoulder_rotation"] = math.degrees(math.atan2(_dot(f, _cross(u, r0)), _dot(f, r0)))
        rp = _perp((-u[0], -u[1], -u[2]), f)
        n = _perp(ts, f)
        minus_f = (-f[0], -f[1], -f[2])
        out["forearm_pronation"] = math.degrees(
            math.atan2(_dot(_cross(rp, n), minus_f), _dot(rp, n))
        )
    return out


# --- the ball shoulder -------------------------------------------------------------------------
Rows = tuple[Vec, Vec, Vec]
#: step of the finite difference of :func:`coordinate_gradient` [rad]
GRADIENT_STEP = 1e-6
_SIN_PROJECTION = math.sin(math.radians(arm_model.MIN_PROJECTION_DEG))


def quat_rows(q: Sequence[float]) -> Rows:
    """The rotation matrix (rows) of a unit quaternion w-x-y-z."""
    w, x, y, z = q
    return (
        (1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)),
        (2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)),
        (2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)),
    )


def humerus_axes(q: Sequence[float], side: float) -> tuple[Vec, Vec]:
    """The upper arm's direction ``u`` (elbow from shoulder) and its forward axis ``y_h`` (where a
    flexed forearm points) in trunk axes, side-normalised (a left arm mirrored x -> -x), of the
    ball's quaternion ``q`` (w-x-y-z, the humerus in the trunk's axes; identity: arm hanging)."""
    r = quat_rows(q)
    return (-side * r[0][2], -r[1][2], -r[2][2]), (side * r[0][1], r[1][1], r[2][1])


def swing_reference(u: Vec) -> Vec:
    """:func:`rehablfd.patients.arm_model.swing_reference` of one direction (Rodrigues written
    out for ``h = (0, 0, -1)``, ``v = (0, 1, 0)``); NaN straight up."""
    c = -u[2]
    if 1.0 + c < 1e-9:
        return (NAN, NAN, NAN)
    k = -u[0] / (1.0 + c)
    return (u[1] * k, c - u[0] * k, u[1])


def _twist(u: Vec, forward: Vec, ref: Vec) -> float:
    r = _perp(ref, u)
    return math.atan2(_dot(forward, _cross(u, r)), _dot(forward, r))


def shoulder_coordinates(q: Sequence[float], side: float) -> dict[str, float]:
    """The ball's coordinates [rad] from its quaternion: the perception module's
    ``shoulder_abduction`` ``atan2(u_x, -u_z)``, ``shoulder_flexion`` ``asin(u_y)`` and
    ``shoulder_rotation`` (about ``u`` from ``y`` made normal to ``u``), and the arm model's
    ``plane_of_elevation``, ``elevation`` and ``axial_rotation`` (from the swing reference), each
    measured on the humerus's forward axis ``y_h`` in place of the forearm (the two agree wherever
    the forearm defines them: ``f`` made normal to ``u`` is ``y_h sin(elbow)``)."""
    u, yh = humerus_axes(q, side)
    return {
        "shoulder_abduction": math.atan2(u[0], -u[2]),
        "shoulder_flexion": math.asin(max(-1.0, min(1.0, u[1]))),
        "shoulder_rotation": _twist(u, yh, (0.0, 1.0, 0.0)),
        "plane_of_elevation": math.atan2(u[1], u[0]),
        "elevation": math.acos(max(-1.0, min(1.0, -u[2]))),
        "axial_rotation": _twist(u, yh, swing_reference(u)),
    }


def _quat_mul(a: Sequence[float], b: Sequence[float]) -> tuple[float, float, float, float]:
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return (
        aw * bw - ax * bx - ay * by - az * bz,
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
    )


def coordinate_gradient(name: str, q: Sequence[float], side: float) -> Vec:
    """``∂c/∂ω`` (3,) of coordinate ``name`` (a key of :func:`shoulder_coordinates`) at the ball's
    quaternion ``q``, ``ω`` the ball's angular velocity in its own (child) frame, MuJoCo's ball
    ``qvel``: the coordinate's rate is ``g · ω`` and a torque ``τ`` on the coordinate is the
    generalised force ``τ g`` on the ball's three dofs (virtual work). One-sided finite
    differences of :data:`GRADIENT_STEP`, angle differences wrapped to (-π, π]."""
    c0 = shoulder_coordinates(q, side)[name]
    h = GRADIENT_STEP
    s = math.sin(0.5 * h)
    out = []
    for axis in ((s, 0.0, 0.0), (0.0, s, 0.0), (0.0, 0.0, s)):
        c = shoulder_coordinates(_quat_mul(q, (math.cos(0.5 * h), *axis)), side)[name]
        out.append(math.remainder(c - c0, math.tau) / h)
    return (out[0], out[1], out[2])


def chart_angles_deg(q: Sequence[float], side: float, elbow_flexion_deg: float) -> dict[str, float]:
    """The arm model's reported angles [deg] (:data:`rehablfd.patients.arm_model.CHART_ANGLES`) of
    the ball's quaternion, NaN where :func:`rehablfd.patients.arm_model.arm_angles` is: the plane
    below :data:`~rehablfd.patients.arm_model.MIN_ELEVATION_FOR_PLANE_DEG` of elevation, the axial
    rotation below :data:`~rehablfd.patients.arm_model.MIN_FLEXION_FOR_ROTATION_DEG` of elbow flexion
    or above :data:`~rehablfd.patients.arm_model.MAX_ELEVATION_FOR_ROTATION_DEG`, the forward
    flexion within :data:`~rehablfd.patients.arm_model.MIN_PROJECTION_DEG` of pointing sideways,
    the horizontal adduction more than
    :data:`~rehablfd.patients.arm_model.HORIZONTAL_BAND_DEG` from the horizontal."""
    u, yh = humerus_axes(q, side)
    elevation = math.degrees(math.acos(max(-1.0, min(1.0, -u[2]))))
    plane = (
        math.degrees(math.atan2(u[1], u[0]))
        if elevation >= arm_model.MIN_ELEVATION_FOR_PLANE_DEG
        else NAN
    )
    rotation_defined = (
        elbow_flexion_deg >= arm_model.MIN_FLEXION_FOR_ROTATION_DEG
        and elevation <= arm_model.MAX_ELEVATION_FOR_ROTATION_DEG
    )
    return {
        "plane_of_elevation": plane,
        "elevation": elevation,
        "axial_rotation": math.degrees(_twist(u, yh, swing_reference(u)))
        if rotation_defined
        else NAN,
        "forward_flexion": (
            math.degrees(math.atan2(u[1], -u[2]))
            if math.hypot(u[1], u[2]) >= _SIN_PROJECTION
            else NAN
        ),
        "horizontal_adduction": plane
        if abs(elevation - 90.0) <= arm_model.HORIZONTAL_BAND_DEG
        else NAN,
    }
