"""The effort-modulated virtual-tunnel law (paper §III-C-1, eqs. 1-5) as scalar functions.

Every function takes and returns plain floats and tuples: at 500 Hz on 3-vectors pure-Python
arithmetic is several times faster than numpy (no array allocation, no dispatch). Nothing here
validates or raises on finite inputs; the step checks the inputs and halts on anything else.

Notation (code -> paper, docs/conventions.md):

===========  ===================  =================================================  =======
code         paper                meaning                                            unit
===========  ===================  =================================================  =======
``u_t``      u_t                  forward unit tangent ``-dp/ds / ‖dp/ds‖`` (eq. 1)  –
``f_ex``     f_ex                 force the patient applies on the robot             N
``f_t_raw``  f_ex · u_t           tangential projection before the deadband          N
``f_t``      f_t                  tangential effort after the deadband (eq. 2)       N
``f_o``      f_o                  orthogonal force ``f_ex - f_t_raw u_t`` (eq. 3)    N
``kappa``    max(ε_min, ε+γ f_t)  progression factor of eq. 4                        –
``tau``      τ                    temporal scaling (the demonstration's duration)    s
``alpha_s``  α_s                  canonical decay, ``s_end = exp(-α_s)``             –
``s``        s                    phase                                              –
``s_dot``    ṡ                    phase rate                                         1/s
``a_stiff``  A_stiff              diagonal orthogonal admittance (eq. 5)             m/(N s)
``v_wall``   v_wall               orthogonal admittance velocity (eq. 5)             m/s
===========  ===================  =================================================  =======

Sign conventions: the phase decreases forward (``ṡ < 0``), so the direction of forward progress
is ``-dp/ds``; the paper's ``u_t = v_ref/‖v_ref‖`` equals it whenever ``ṡ < 0`` and, unlike
``v_ref``, stays defined when the pace is zero or reversed. ``f_t > 0`` pushes forward.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

if TYPE_CHECKING:  # pragma: no cover - typing only
    from rehablfd.learning.reference import ReferencePath

Vec3 = tuple[float, float, float]
Quat = tuple[float, float, float, float]

#: absolute floor on ``‖dp/ds‖`` [m per unit phase] (a path that does not move)
DP_DS_MIN = 1e-9
#: the tangent is trusted where ``‖dp/ds‖`` exceeds this fraction of the path's mean
#: ``‖dp/ds‖``; below, at the resting ends of a DMP path, the last trusted one is held (the
#: table's end derivative there is tiny and its sign unreliable)
TANGENT_TRUST_FRACTION = 1e-3
#: the chord that gives the tangent at a path end is at least this long [m] (0.1 mm)
CHORD_MIN_M = 1e-4


def forward_tangent(dp_ds: Vec3, previous: Vec3, trust: float = DP_DS_MIN) -> tuple[Vec3, float]:
    """Forward unit tangent ``u_t`` (eq. 1) from the path derivative, and ``‖dp/ds‖``.

    Parameters
    ----------
    dp_ds : tuple (3,)
        Path derivative with respect to the phase [m per unit phase].
    previous : tuple (3,)
        Tangent to keep where ``‖dp/ds‖ < trust``.
    trust : float
        Smallest ``‖dp/ds‖`` whose direction is used [m per unit phase] (see
        :func:`tangent_trust`).

    Returns
    -------
    u_t : tuple (3,)
        ``-dp/ds / ‖dp/ds‖`` (forward is ``ṡ < 0``), or ``previous``.
    norm : float
        ``‖dp/ds‖`` [m per unit phase].
    """
    x, y, z = dp_ds
    n = math.sqrt(x * x + y * y + z * z)
    if n < trust:
        return previous, n
    inv = -1.0 / n
    return (x * inv, y * inv, z * inv), n


def tangent_trust(path: ReferencePath) -> float:
    """``TANGENT_TRUST_FRACTION`` of the mean ``‖dp/ds‖`` (path length over phase span), and at
    least ``DP_DS_MIN`` [m per unit phase]."""
    span = path.s_start - path.s_end
    return max(DP_DS_MIN, TANGENT_TRUST_FRACTION * path.length() / span)


def chord_tangent(path: ReferencePath, s: float) -> Vec3:
    """Forward unit tangent at ``s`` from a chord: ``p(s - h) - p(s)`` with ``h`` growing until
    the chord is longer than ``CHORD_MIN_M``.

    Used at the start (``s = 1``), where a DMP is at rest: the table's derivative there is
    ~1e-7 m per unit phase and can even point backwards, while a 0.1 mm chord gives the direction
    the path actually leaves in. A path that never moves returns ``(0, 0, 0)`` (then ``f_t = 0``
    and ``f_o = f_ex``).
    """
    p0 = path.sample(s).position
    span = path.s_start - path.s_end
    h = span * 1e-6
    while h <= 2.0 * span:
        a = (path.sample(max(s - h, path.s_end)).position - p0).tolist()
        la = math.sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2])
        if la > CHORD_MIN_M:
            return (a[0] / la, a[1] / la, a[2] / la)
        h *= 2.0
    return (0.0, 0.0, 0.0)


def deadband(x: float, width: float) -> float:
    """Soft deadband: ``sign(x) max(|x| - width, 0)`` [N] (continuous, so the pace never jumps
    by ``γ·width`` when the effort crosses the band's edge)."""
    if x > width:
        return x - width
    if x < -width:
        return x + width
    return 0.0


def decompose(f_ex: Vec3, u_t: Vec3, band: float) -> tuple[float, float, Vec3]:
    """Tangential effort and orthogonal force (eqs. 2-3).

    Parameters
    ----------
    f_ex : tuple (3,)
        Measured interaction force [N].
    u_t : tuple (3,)
        Forward unit tangent.
    band : float
        Deadband on the tangential effort [N].

    Returns
    -------
    f_t : float
        ``deadband(f_ex · u_t)`` [N], the effort that drives the pace.
    f_t_raw : float
        ``f_ex · u_t`` [N].
    f_o : tuple (3,)
        ``f_ex - (f_ex · u_t) u_t`` [N]: exactly orthogonal to ``u_t`` (the deadband only shapes
        the effort, it does not leak force into the orthogonal channel).
    """
    fx, fy, fz = f_ex
    ux, uy, uz = u_t
    raw = fx * ux + fy * uy + fz * uz
    return deadband(raw, band), raw, (fx - raw * ux, fy - raw * uy, fz - raw * uz)


def progression_factor(f_t: float, eps: float, eps_min: float, gamma: float) -> float:
    """``κ = max(ε_min, ε + γ f_t)`` of eq. 4 (before the demonstration-pace cap)."""
    k = eps + gamma * f_t
    return max(eps_min, k)


def demonstration_alpha(s_end: float) -> float:
    """The canonical decay ``α_s = -ln(s_end)`` of a path tabulated at nominal timing (the phase
    reaches ``s_end = exp(-α_s)`` at ``t = τ``, docs/conventions.md)."""
    return -math.log(s_end)


def phase_rate(kappa: float, s: float, tau: float, alpha_s: float) -> float:
    """Eq. 4 solved for the rate, with the canonical decay explicit: ``ṡ = -α_s κ s / τ`` [1/s].

    The paper writes ``τ ṡ = -κ s`` with ``α_s`` absorbed into ``τ``; with ``τ`` the
    demonstration's duration (the DMP's τ) and ``α_s`` its decay, ``κ = 1`` is exactly the
    demonstration's pace, which is what "never faster than the demonstration" (``κ <= 1``) and
    the passive ``ε = α`` (a fraction of the demonstrated speed) mean.
    """
    return -alpha_s * kappa * s / tau


def wall_velocity(a_stiff: Vec3, f_o: Vec3, u_t: Vec3) -> Vec3:
    """Orthogonal admittance ``v_wall = A_stiff f_o`` (eq. 5) [m/s], kept orthogonal to ``u_t``.

    With an anisotropic diagonal ``A_stiff`` the product can acquire a tangential component that
    would move the TCP along the path without moving the phase; it is removed so that progress
    stays governed by the phase alone (the paper's decoupling). For ``A = a I`` this is a no-op.
    """
    vx, vy, vz = a_stiff[0] * f_o[0], a_stiff[1] * f_o[1], a_stiff[2] * f_o[2]
    ux, uy, uz = u_t
    d = vx * ux + vy * uy + vz * uz
    return (vx - d * ux, vy - d * uy, vz - d * uz)


def rotvec_between(q_to: Quat, q_from: Quat) -> Vec3:
    """Rotation vector [rad] of ``q_to ⊗ conj(q_from)`` on the short way (fixed-frame axes).

    The same as :func:`rehablfd.geometry.quaternion.relative_rotvec`, in scalar arithmetic.
    """
    w1, x1, y1, z1 = q_to
    w2, x2, y2, z2 = q_from
    # q_to * conj(q_from)
    w = w1 * w2 + x1 * x2 + y1 * y2 + z1 * z2
    x = -w1 * x2 + x1 * w2 - y1 * z2 + z1 * y2
    y = -w1 * y2 + x1 * z2 + y1 * w2 - z1 * x2
    z = -w1 * z2 - x1 * y2 + y1 * x2 + z1 * w2
    if w < 0.0:
        w, x, y, z = -w, -x, -y, -z
    nv = math.sqrt(x * x + y * y + z * z)
    if nv < 1e-12:
        return (2.0 * x, 2.0 * y, 2.0 * z)
    scale = 2.0 * math.atan2(nv, w) / nv
    return (x * scale, y * scale, z * scale)


def norm3(v: Vec3) -> float:
    """Euclidean norm of a 3-tuple."""
    return math.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2])


def clip_norm(v: Vec3, limit: float) -> tuple[Vec3, bool]:
    """Scale ``v`` down to ``‖v‖ <= limit``; returns the vector and whether it was scaled."""
    n = math.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2])
    if n <= limit:
        return v, False
    k = limit / n
    return (v[0] * k, v[1] * k, v[2] * k), True


def rate_limit(target: Vec3, previous: Vec3, max_change: float) -> tuple[Vec3, bool]:
    """Move from ``previous`` towards ``target`` by at most ``max_change`` in norm.

    The change is scaled as a vector (its direction is kept), so a limited command still points
    where the law wants it to go. Returns the new vector and whether the limit was active.
    """
    dx, dy, dz = target[0] - previous[0], target[1] - previous[1], target[2] - previous[2]
    n = math.sqrt(dx * dx + dy * dy + dz * dz)
    if n <= max_change:
        return target, False
    k = max_change / n
    return (previous[0] + dx * k, previous[1] + dy * k, previous[2] + dz * k), True
