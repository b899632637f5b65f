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

With the patient's hinge chain (abduction about −y, flexion about x, rotation about −z; the left
arm mirrored) these are the hinge angles themselves for |flexion| < 90°.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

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
        "shoulder_abduction": (math.degrees(math.atan2(u[0], -u[2]))
                               if math.hypot(u[0], u[2]) >= MIN_FRONTAL_PROJECTION else NAN),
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
        out["forearm_pronation"] = math.degrees(math.atan2(_dot(_cross(rp, n), minus_f), _dot(rp, n)))
    return out
