"""The reference path as a pure function of the phase.

A DMP learned from a demonstration is rolled out **once**, offline, at its nominal timing, and
the resulting pose sequence is stored as a table over the phase ``s`` (``s = 1`` start, ``s``
decreasing towards ``s_end`` at the goal). At run time the controller moves ``s`` at any pace,
stops it or moves it backwards; :meth:`ReferencePath.sample` evaluates the table at ``s``. The
geometric path therefore cannot depend on the pace, and a reversal retraces exactly the path
travelled — by construction, not by integration accuracy (unlike stepping the DMP's transformation
system with an externally driven phase, which drifts).

Interpolation between knots ``s_k < s < s_{k+1}`` (``u = (s − s_k) / h_k``, ``h_k = s_{k+1} − s_k``):

* position: cubic Hermite spline (C1), tangents ``dp/ds`` at the knots by second-order finite
  differences on the non-uniform knots; stored as per-interval polynomial coefficients
  ``p(u) = c0 + c1 u + c2 u² + c3 u³``;
* orientation: geodesic (SLERP) at constant rate, ``q(s) = exp(½ ω_k (s − s_k)) ⊗ q_k`` with
  ``ω_k = rotvec(q_{k+1} ⊗ q̄_k) / h_k`` the knot interval's angular velocity per unit phase —
  exact at the knots, C0 between them, ≪ 0.01° from the DMP at the default 2 000 knots.

:meth:`ReferencePath.sample` runs inside the 500 Hz control step: it does a ``bisect`` on a list
of floats and plain float arithmetic on precomputed coefficients (no numpy calls but the one
that packs the result).

Notation (docs/conventions.md):
    ``p(s)`` [m] body-frame position, ``dp_ds`` [m per unit phase], ``q(s)`` w-x-y-z,
    ``omega_ds`` [rad per unit phase] body-frame angular velocity per unit phase, so the
    reference velocities at a pace ``s_dot`` [1/s] are ``v_ref = dp_ds * s_dot`` and
    ``w_ref = omega_ds * s_dot``.
"""

from __future__ import annotations

import math
from bisect import bisect_right
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rehablfd.errors import ParameterError
from rehablfd.geometry import quaternion as quat

Array = NDArray[np.float64]


@dataclass(frozen=True)
class PathSample:
    """The reference at one phase value (fresh arrays, safe to keep or modify)."""

    s: float
    position: Array  # (3,) [m]
    dp_ds: Array  # (3,) [m / unit phase]
    quaternion: Array  # (4,) w-x-y-z
    omega_ds: Array  # (3,) [rad / unit phase], body frame

    def linear_velocity(self, s_dot: float) -> Array:
        """``v_ref = dp_ds * s_dot`` [m/s] at the pace ``s_dot`` [1/s] (forward: ``s_dot < 0``)."""
        return self.dp_ds * s_dot

    def angular_velocity(self, s_dot: float) -> Array:
        """``w_ref = omega_ds * s_dot`` [rad/s], body frame."""
        return self.omega_ds * s_dot


@dataclass(frozen=True, eq=False)  # holds arrays: identity equality
class PathSamples:
    """The reference at many phase values: :meth:`ReferencePath.sample_many`."""

    s: Array  # (n,)
    positions: Array  # (n, 3) [m]
    dp_ds: Array  # (n, 3) [m / unit phase]
    quaternions: Array  # (n, 4) w-x-y-z
    omega_ds: Array  # (n, 3) [rad / unit phase]


def _check_table(s: Array, p: Array, q: Array) -> None:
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


class ReferencePath:
    """A pose path tabulated over the phase on ``[s_end, s_start]`` (``s_start <= 1``).

    Args:
        phases: ``(n,)`` strictly decreasing, from 1 (start) to ``s_end`` > 0.
        positions: ``(n, 3)`` [m].
        quaternions: ``(n, 4)`` w-x-y-z unit quaternions (sign continuity is enforced).

    Phases outside ``[s_end, s_start]`` are clamped: before the start the path holds the start
    pose, past the end it holds the goal pose, with zero derivatives. On the interval (ends
    included) the spline and its derivative are returned; a DMP starts and ends at rest, so
    ``dp_ds`` tends to zero at both ends.
    """

    def __init__(self, phases: ArrayLike, positions: ArrayLike, quaternions: ArrayLike) -> None:
        s = np.array(phases, dtype=float)
        p = np.array(positions, dtype=float)
        q = np.array(quaternions, dtype=float)
        _check_table(s, p, q)
        q = quat.make_continuous(quat.check_quaternion(q, "reference path quaternions"))
        # Store in increasing-s order for bisection.
        self._s = s[::-1].copy()
        self._p = p[::-1].copy()
        self._q = q[::-1].copy()
        for arr in (self._s, self._p, self._q):
            arr.setflags(write=False)
        h = np.diff(self._s)
        # Hermite tangents: centred differences on the non-uniform knots (second order).
        self._dp = np.gradient(self._p, self._s, axis=0, edge_order=2)
        # Angular velocity per unit phase of each knot interval, body frame.
        rel = quat.multiply(self._q[1:], quat.conjugate(self._q[:-1]))
        self._omega = quat.to_rotvec(rel) / h[:, None]
        self.s_end = float(self._s[0])
        self.s_start = float(self._s[-1])
        self._log_span = math.log(self.s_start / self.s_end)
        self._build_intervals(h)

    def _build_intervals(self, h: Array) -> None:
        """Per-interval rows ``(s_k, 1/h_k, c0..c3 (xyz), q_k, ω_k)`` as tuples of floats."""
        p0, p1 = self._p[:-1], self._p[1:]
        m0, m1 = self._dp[:-1] * h[:, None], self._dp[1:] * h[:, None]
        c2 = -3.0 * p0 - 2.0 * m0 + 3.0 * p1 - m1
        c3 = 2.0 * p0 + m0 - 2.0 * p1 + m1
        rows = np.column_stack((self._s[:-1], 1.0 / h, p0, m0, c2, c3, self._q[:-1], self._omega))
        self._rows: list[tuple[float, ...]] = [tuple(r) for r in rows.tolist()]
        self._knots: list[float] = self._s.tolist()
        self._last = len(self._rows) - 1
        self._coef = (h, p0, m0, c2, c3)

    # ------------------------------------------------------------------ table access
    @property
    def phases(self) -> Array:
        """Knot phases, decreasing from the start (copy)."""
        return self._s[::-1].copy()

    @property
    def positions(self) -> Array:
        """Knot positions [m], from the start (copy)."""
        return self._p[::-1].copy()

    @property
    def quaternions(self) -> Array:
        """Knot orientations w-x-y-z, from the start (copy)."""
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

    def progress(self, s: float) -> float:
        """Progress ``ln(s_start / s) / ln(s_start / s_end)`` in [0, 1] (docs/conventions.md): the
        share of the demonstration's duration that phase ``s`` corresponds to (the canonical system
        is ``s = exp(-α_s t / τ)``). NaN for a NaN phase."""
        sv = float(s)
        if not sv > 0.0:
            return 1.0 if sv <= 0.0 else math.nan
        return min(1.0, max(0.0, math.log(self.s_start / sv) / self._log_span))

    # ------------------------------------------------------------------ evaluation
    def _held(self, sv: float) -> PathSample:
        k = 0 if sv < self.s_end else -1
        zero = np.zeros(3)
        return PathSample(sv, self._p[k].copy(), zero, self._q[k].copy(), zero.copy())

    def sample(self, s: float) -> PathSample:
        """Reference pose and its phase derivatives at phase ``s``.

        Clamped outside ``[s_end, s_start]`` (see the class docstring).

        Raises
        ------
        ParameterError
            ``s`` is NaN or inf.
        """
        sv = float(s)
        if not (self.s_end <= sv <= self.s_start):
            if not math.isfinite(sv):
                raise ParameterError("reference path: phase is NaN or inf")
            return self._held(sv)
        k = min(bisect_right(self._knots, sv) - 1, self._last)
        (s0, ih, ax, ay, az, bx, by, bz, cx, cy, cz, dx, dy, dz, qw, qx, qy, qz, wx, wy, wz) = (
            self._rows[k]
        )
        d = sv - s0
        u = d * ih
        px = ax + u * (bx + u * (cx + u * dx))
        py = ay + u * (by + u * (cy + u * dy))
        pz = az + u * (bz + u * (cz + u * dz))
        vx = (bx + u * (2.0 * cx + 3.0 * u * dx)) * ih
        vy = (by + u * (2.0 * cy + 3.0 * u * dy)) * ih
        vz = (bz + u * (2.0 * cz + 3.0 * u * dz)) * ih
        # e = exp(½ ω d), then e ⊗ q_k
        rx, ry, rz = 0.5 * d * wx, 0.5 * d * wy, 0.5 * d * wz
        th = math.sqrt(rx * rx + ry * ry + rz * rz)
        ew = math.cos(th)
        sc = math.sin(th) / th if th > 1e-12 else 1.0
        ex, ey, ez = sc * rx, sc * ry, sc * rz
        out = np.array(
            (
                px,
                py,
                pz,
                vx,
                vy,
                vz,
                ew * qw - ex * qx - ey * qy - ez * qz,
                ew * qx + ex * qw + ey * qz - ez * qy,
                ew * qy - ex * qz + ey * qw + ez * qx,
                ew * qz + ex * qy - ey * qx + ez * qw,
                wx,
                wy,
                wz,
            )
        )
        return PathSample(sv, out[0:3], out[3:6], out[6:10], out[10:13])

    def sample_many(self, phases: ArrayLike) -> PathSamples:
        """Vectorised :meth:`sample` over ``(n,)`` phases (same values, same clamping)."""
        s = np.array(phases, dtype=float).reshape(-1)
        if not np.all(np.isfinite(s)):
            raise ParameterError("reference path: phases contain NaN or inf")
        inside = (s >= self.s_end) & (s <= self.s_start)
        sc = np.clip(s, self.s_end, self.s_start)
        k = np.clip(np.searchsorted(self._s, sc, side="right") - 1, 0, self._last)
        h, a, b, c, dd = self._coef
        d = sc - self._s[k]
        u = (d / h[k])[:, None]
        pos = a[k] + u * (b[k] + u * (c[k] + u * dd[k]))
        dpos = (b[k] + u * (2.0 * c[k] + 3.0 * u * dd[k])) / h[k][:, None]
        omega = self._omega[k]
        qv = quat.multiply(quat.exp(0.5 * omega * d[:, None]), self._q[k])
        dpos[~inside] = 0.0
        omega = np.where(inside[:, None], omega, 0.0)
        return PathSamples(s, pos, dpos, qv, omega)
