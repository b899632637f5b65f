"""The reference path as a pure function of the phase.

A DMP learned from a demonstration is rolled out **once**, offline, at its nominal timing, and
the resulting pose sequence is stored as a table over the phase ``s`` (``s = 1`` start, ``s``
decreasing towards ``s_end`` at the goal). At run time the controller moves ``s`` at any pace,
stops it or moves it backwards; :meth:`ReferencePath.sample` evaluates the table at ``s``. The
geometric path therefore cannot depend on the pace, and a reversal retraces exactly the path
travelled — by construction, not by integration accuracy (unlike stepping the DMP's transformation
system with an externally driven phase, which drifts).

Interpolation: position is a cubic Hermite spline in ``s`` (C1, derivatives from the table);
orientation is SLERP-free first-order: the quaternion at ``s`` is ``exp(½ ω_s Δs) * q_k`` from the
nearest lower knot, with ``ω_s`` the knot's angular velocity per unit phase — accurate to
≪0.01° at the default 2 000 knots.

Notation (docs/conventions.md):
    ``p(s)`` [m] body-frame position, ``dp_ds`` [m per unit phase], ``q(s)`` w-x-y-z,
    ``omega_ds`` [rad per unit phase] body-frame angular velocity per unit phase, so the
    reference velocities at a pace ``s_dot`` [1/s] are ``v_ref = dp_ds * s_dot`` and
    ``w_ref = omega_ds * s_dot``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rehablfd.errors import ParameterError
from rehablfd.geometry import quaternion as quat

Array = NDArray[np.float64]


@dataclass(frozen=True)
class PathSample:
    """The reference at one phase value."""

    s: float
    position: Array  # (3,) [m]
    dp_ds: Array  # (3,) [m / unit phase]
    quaternion: Array  # (4,) w-x-y-z
    omega_ds: Array  # (3,) [rad / unit phase], body frame


class ReferencePath:
    """A pose path tabulated over the phase on ``[s_end, 1]``.

    Args:
        phases: ``(n,)`` strictly decreasing, from 1 (start) to ``s_end`` > 0.
        positions: ``(n, 3)`` [m].
        quaternions: ``(n, 4)`` w-x-y-z unit quaternions (sign continuity is enforced).

    Phases outside ``[s_end, 1]`` are clamped: before the start the path holds the start pose,
    past the end it holds the goal pose, with zero derivative.
    """

    def __init__(self, phases: ArrayLike, positions: ArrayLike, quaternions: ArrayLike) -> None:
        s = np.array(phases, dtype=float)
        p = np.array(positions, dtype=float)
        q = np.array(quaternions, dtype=float)
        n = s.shape[0] if s.ndim == 1 else -1
        if s.ndim != 1 or n < 4:
            raise ParameterError(f"reference path: need at least 4 phase samples, got shape {s.shape}")
        if p.shape != (n, 3) or q.shape != (n, 4):
            raise ParameterError(
                f"reference path: positions {p.shape} / quaternions {q.shape} do not match {n} phases"
            )
        if not (np.all(np.isfinite(s)) and np.all(np.isfinite(p)) and np.all(np.isfinite(q))):
            raise ParameterError("reference path: contains NaN or inf")
        if np.any(np.diff(s) >= 0.0) or s[-1] <= 0.0 or s[0] > 1.0 + 1e-12:
            raise ParameterError("reference path: phases must decrease strictly from <= 1 to > 0")
        q = quat.make_continuous(quat.check_quaternion(q, "reference path quaternions"))
        # Store in increasing-s order for searchsorted.
        self._s = s[::-1].copy()
        self._p = p[::-1].copy()
        self._q = q[::-1].copy()
        ds = np.diff(self._s)
        # Position derivative: centred differences (one-sided at the ends) → Hermite tangents.
        self._dp = np.gradient(self._p, self._s, axis=0, edge_order=2)
        # Angular velocity per unit phase between knots k and k+1, in the body frame.
        rel = quat.multiply(self._q[1:], quat.conjugate(self._q[:-1]))
        self._omega = quat.to_rotvec(rel) / ds[:, None]
        self._omega = np.vstack((self._omega, self._omega[-1:]))
        self.s_end = float(self._s[0])
        self.s_start = float(self._s[-1])

    @property
    def phases(self) -> Array:
        """Knot phases, decreasing from the start (copy)."""
        return self._s[::-1].copy()

    @property
    def positions(self) -> Array:
        return self._p[::-1].copy()

    @property
    def quaternions(self) -> Array:
        return self._q[::-1].copy()

    @property
    def start_position(self) -> Array:
        return self._p[-1].copy()

    @property
    def goal_position(self) -> Array:
        return self._p[0].copy()

    def length(self) -> float:
        """Path length [m] (sum of knot-to-knot distances)."""
        return float(np.sum(np.linalg.norm(np.diff(self._p, axis=0), axis=1)))

    def sample(self, s: float) -> PathSample:
        """Reference pose and its phase derivatives at phase ``s`` (clamped to ``[s_end, 1]``)."""
        sv = float(s)
        if not np.isfinite(sv):
            raise ParameterError("reference path: phase is NaN or inf")
        if sv <= self.s_end or sv >= self.s_start:
            k = 0 if sv <= self.s_end else -1
            zero = np.zeros(3)
            return PathSample(sv, self._p[k].copy(), zero, self._q[k].copy(), zero.copy())
        k = int(np.searchsorted(self._s, sv, side="right")) - 1
        s0, s1 = self._s[k], self._s[k + 1]
        h = s1 - s0
        u = (sv - s0) / h
        p0, p1 = self._p[k], self._p[k + 1]
        m0, m1 = self._dp[k] * h, self._dp[k + 1] * h
        u2, u3 = u * u, u * u * u
        pos = (2 * u3 - 3 * u2 + 1) * p0 + (u3 - 2 * u2 + u) * m0 + (-2 * u3 + 3 * u2) * p1 + (u3 - u2) * m1
        dpos = ((6 * u2 - 6 * u) * p0 + (3 * u2 - 4 * u + 1) * m0 + (-6 * u2 + 6 * u) * p1 + (3 * u2 - 2 * u) * m1) / h
        omega = self._omega[k]
        qv = quat.multiply(quat.exp(0.5 * omega * (sv - s0)), self._q[k])
        return PathSample(sv, pos, dpos, qv, omega.copy())
