"""Emulation of the UR5e's Cartesian velocity interface (ur_rtde ``speedL``): numpy and LAPACK
(scipy), no simulator.

What the controller box does between ``speedL(twist, a)`` and the joints, as modelled here:

1. **Latency** — a command becomes active ``latency`` after it is sent (a FIFO of whole control
   periods; 2 ms by default, the paper's τ_d).
2. **Acceleration limit** — the active Cartesian twist moves towards the commanded one with a
   bounded rate: ``‖Δv‖ ≤ a·T`` on the linear part and ``‖Δω‖ ≤ a·(α_max/a_max)·T`` on the angular
   part, where ``a = min(requested, max_acceleration)`` [m/s²] and ``T`` the period.
3. **Inverse differential kinematics** — damped least squares on the TCP Jacobian ``J`` (base
   frame, rows v then ω): ``q̇* = Jᵀ (J Jᵀ + λ² I)⁻¹ v`` (= ``V diag(σ/(σ² + λ²)) Uᵀ v`` with
   ``J = U Σ Vᵀ``) and ``λ² = (1 − (σ_min/ε)²) λ_max²`` when ``σ_min < ε``, else 0 (Chiaverini
   1997; Nakamura & Hanafusa 1986). Joints are slowed linearly inside ``joint_limit_margin`` of a limit when
   moving towards it; the whole vector is scaled down uniformly to respect the joint speed limits
   (so the direction of motion is kept). The servo does not take an SVD every period
   (:class:`DampedLeastSquares`): Weyl's inequality bounds ``σ_min`` from the last SVD, and while the
   bound proves ``σ_min ≥ ε`` (so ``λ = 0``) the same ``q̇*`` is the LU solution of ``J q̇* = v``.
4. **Inner velocity loop** — each joint's velocity follows ``q̇*`` as a first-order lag with time
   constant ``time_constant`` (the paper's T_c ≈ 10 ms), integrated exactly per physics sub-step;
   the joint position reference is its integral. The simulator's stiff joint PD (with this
   acceleration as feed-forward) tracks it.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.linalg import lapack

from rehablfd.control.params import CONTROL_PERIOD_S
from rehablfd.errors import ParameterError
from rehablfd.sim import ur5e_dh

Array = NDArray[np.float64]


@dataclass(frozen=True)
class ServoConfig:
    """Parameters of the speedL emulation (SI units).

    Attributes
    ----------
    period : float
        Control period [s].
    latency : float
        Command latency [s], a whole number of periods (0 allowed).
    time_constant : float
        Inner joint-velocity loop time constant [s].
    max_acceleration : float
        Robot-side limit on the TCP linear acceleration [m/s²]; ``send``'s argument is clipped to it.
    max_angular_acceleration : float
        Limit on the TCP angular acceleration [rad/s²] at ``max_acceleration``; a smaller requested
        acceleration scales it proportionally.
    max_linear_speed : float
        Commanded TCP speeds above this are scaled down [m/s].
    max_angular_speed : float
        [rad/s], likewise.
    stop_deceleration : float
        Deceleration of :meth:`SpeedLServo.stop` [m/s²] (ur_rtde ``speedStop`` default 10).
    singular_threshold : float
        ``ε``: smallest singular value of ``J`` below which damping starts [-].
    max_damping : float
        ``λ_max`` at a singularity [-].
    joint_limit_margin : float
        Distance to a joint limit inside which motion towards it is slowed [rad].
    tcp_force_limit : float
        Force at the TCP above which the emulated safety system makes a protective stop [N]
        (UR's default "normal" force limit is 150 N).
    """

    period: float = CONTROL_PERIOD_S
    latency: float = 0.002
    time_constant: float = 0.010
    max_acceleration: float = 2.0
    max_angular_acceleration: float = 4.0
    max_linear_speed: float = 1.0
    max_angular_speed: float = 2.0
    stop_deceleration: float = 10.0
    singular_threshold: float = 0.04
    max_damping: float = 0.04
    joint_limit_margin: float = 0.15
    tcp_force_limit: float = 150.0

    def __post_init__(self) -> None:
        positive = (
            "period",
            "time_constant",
            "max_acceleration",
            "max_angular_acceleration",
            "max_linear_speed",
            "max_angular_speed",
            "stop_deceleration",
            "singular_threshold",
            "max_damping",
            "joint_limit_margin",
            "tcp_force_limit",
        )
        for name in positive:
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0.0):
                raise ParameterError(f"ServoConfig.{name}: must be finite and > 0, got {v}")
        if not (math.isfinite(self.latency) and self.latency >= 0.0):
            raise ParameterError(
                f"ServoConfig.latency: must be finite and >= 0, got {self.latency}"
            )
        n = self.latency / self.period
        if abs(n - round(n)) > 1e-9:
            raise ParameterError(
                f"ServoConfig.latency: must be a whole number of periods ({self.period} s), got {self.latency}"
            )

    @property
    def latency_periods(self) -> int:
        return round(self.latency / self.period)


_LIMITS_LO = tuple(float(lim[0]) for lim in ur5e_dh.JOINT_LIMITS)
_LIMITS_HI = tuple(float(lim[1]) for lim in ur5e_dh.JOINT_LIMITS)
_SPEED_LIMITS = tuple(float(v) for v in ur5e_dh.JOINT_SPEED_LIMITS)


def dls_damping(sigma_min: float, threshold: float, max_damping: float) -> float:
    """``λ²`` of the damped least squares for the smallest singular value ``σ_min`` of ``J``."""
    return 0.0 if sigma_min >= threshold else (1.0 - (sigma_min / threshold) ** 2) * max_damping**2


def dls_joint_velocities(
    jacobian: Array, twist: Array, threshold: float, max_damping: float
) -> Array:
    """Damped-least-squares joint velocities ``q̇*`` (n,) for a TCP ``twist`` (6,):
    ``q̇* = V diag(σ/(σ² + λ²)) Uᵀ v`` with ``J = U Σ Vᵀ`` and ``λ²`` from :func:`dls_damping`
    (= ``Jᵀ (J Jᵀ + λ² I)⁻¹ v``; the exact inverse away from singularities, where ``λ = 0``).

    (An SVD of a 6 × 6 matrix costs less than ``np.linalg.solve`` on it here, and gives σ_min.)
    """
    u, sigma, vt = np.linalg.svd(jacobian)
    lam2 = dls_damping(float(sigma[-1]), threshold, max_damping)
    return vt.T @ ((sigma / (sigma * sigma + lam2)) * (u.T @ twist))


class DampedLeastSquares:
    """:func:`dls_joint_velocities` for a square ``J`` (6 × 6) with an SVD only where it can matter.

    Weyl's inequality for singular values, ``σ_min(J) ≥ σ_min(J₀) − ‖J − J₀‖₂ ≥ σ_min(J₀) −
    ‖J − J₀‖_F``, bounds the smallest singular value from the last SVD (at ``J₀``). While that
    bound is ``≥ ε`` the damping is provably zero and ``q̇* = J⁻¹ v``, solved by LU (LAPACK
    ``dgesv``, ≈ 3 µs against ≈ 12 µs for the SVD); otherwise the SVD is taken at ``J`` (the new
    ``J₀``) and the damped SVD form is used. The result equals :func:`dls_joint_velocities` to
    rounding (tested against it); between consecutive 2 ms periods ``J`` moves little, so away
    from singularities the SVD runs rarely (``svd_count``).
    """

    def __init__(self, threshold: float, max_damping: float) -> None:
        self.threshold = float(threshold)
        self.max_damping = float(max_damping)
        self._j0 = np.zeros((6, 6))
        self._sigma0 = -math.inf  # no SVD yet: the first call takes one
        self._diff = np.empty((6, 6))
        self._diff_flat = self._diff.reshape(36)
        self.svd_count = 0  #: SVDs taken so far (for the benchmark)
        self.solve_count = 0  #: periods solved by LU (σ_min ≥ ε proven without an SVD)

    def __call__(self, jacobian: Array, twist: Array) -> Array:
        """``q̇*`` (6,) [rad/s] for the TCP ``twist`` (6,) and the Jacobian (6, 6)."""
        np.subtract(jacobian, self._j0, out=self._diff)
        d = self._diff_flat
        if self._sigma0 - math.sqrt(float(d.dot(d))) >= self.threshold:
            _, _, x, info = lapack.dgesv(jacobian, twist)
            if info == 0:
                self.solve_count += 1
                return x
        u, sigma, vt = np.linalg.svd(jacobian)
        self._j0[:] = jacobian
        self._sigma0 = float(sigma[-1])
        self.svd_count += 1
        lam2 = dls_damping(self._sigma0, self.threshold, self.max_damping)
        return vt.T @ ((sigma / (sigma * sigma + lam2)) * (u.T @ twist))


def limit_joint_velocities(q: Array, qd: Array, margin: float) -> Array:
    """Slow joints moving towards a limit (linear in the distance inside ``margin``), then scale
    the whole vector uniformly to the joint speed limits. (Plain floats: numpy's per-call
    overhead dominates for six elements.)"""
    out = qd.tolist() if isinstance(qd, np.ndarray) else [float(v) for v in qd]
    qs = q.tolist() if isinstance(q, np.ndarray) else [float(v) for v in q]
    ratio = 0.0
    for i in range(6):
        v = out[i]
        dist = (_LIMITS_HI[i] - qs[i]) if v > 0.0 else (qs[i] - _LIMITS_LO[i])
        if dist < margin:
            v *= max(dist, 0.0) / margin
            out[i] = v
        ratio = max(ratio, abs(v) / _SPEED_LIMITS[i])
    arr = np.array(out)
    if ratio > 1.0:
        arr /= ratio
    return arr


def _ramp(active: Array, commanded: Array, max_linear_step: float, max_angular_step: float) -> None:
    """Move the twist ``active`` (6,) in place towards ``commanded`` by at most ``max_linear_step``
    on the linear and ``max_angular_step`` on the angular part (norms). Plain floats."""
    a0, a1, a2, a3, a4, a5 = active.tolist()
    c0, c1, c2, c3, c4, c5 = commanded.tolist()
    d0, d1, d2 = c0 - a0, c1 - a1, c2 - a2
    n = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
    if n <= max_linear_step:
        a0, a1, a2 = c0, c1, c2
    else:
        k = max_linear_step / n
        a0, a1, a2 = a0 + d0 * k, a1 + d1 * k, a2 + d2 * k
    d3, d4, d5 = c3 - a3, c4 - a4, c5 - a5
    n = math.sqrt(d3 * d3 + d4 * d4 + d5 * d5)
    if n <= max_angular_step:
        a3, a4, a5 = c3, c4, c5
    else:
        k = max_angular_step / n
        a3, a4, a5 = a3 + d3 * k, a4 + d4 * k, a5 + d5 * k
    active[:] = (a0, a1, a2, a3, a4, a5)


class SpeedLServo:
    """The stateful speedL emulation for one robot; see the module docstring.

    Use: :meth:`command` whenever the runtime sends, :meth:`begin_period` once per period with the
    current Jacobian, then :meth:`substep` for every physics sub-step.
    """

    def __init__(self, config: ServoConfig, q0: Array) -> None:
        self.config = config
        self.dls = DampedLeastSquares(config.singular_threshold, config.max_damping)
        self._inv_tau = 1.0 / config.time_constant
        self._ref_key: tuple[float, int] = (0.0, 0)
        self._ref_cols: tuple[Array, Array, Array] = (np.zeros((0, 1)),) * 3
        self.reset(q0)

    def reset(self, q0: Array) -> None:
        """Standstill at joint angles ``q0`` [rad]; clears the command queue."""
        self.q_ref = np.array(q0, dtype=float)
        self.qd = np.zeros(6)
        self.qd_target = np.zeros(6)
        self.twist_active = np.zeros(6)
        self._latest: tuple[Array, float] = (np.zeros(6), self.config.max_acceleration)
        self._active = self._latest
        self._queue: deque[tuple[Array, float]] = deque(
            [self._latest] * self.config.latency_periods
        )

    def clip_command(self, twist: Array) -> Array:
        """The twist scaled down to the speed limits (what the robot will actually pursue)."""
        cfg = self.config
        out = np.array(twist, dtype=float)
        x0, x1, x2, x3, x4, x5 = out.tolist()
        v = math.sqrt(x0 * x0 + x1 * x1 + x2 * x2)
        w = math.sqrt(x3 * x3 + x4 * x4 + x5 * x5)
        if v > cfg.max_linear_speed:
            out[:3] *= cfg.max_linear_speed / v
        if w > cfg.max_angular_speed:
            out[3:] *= cfg.max_angular_speed / w
        return out

    def command(self, twist: Array, acceleration: float) -> Array:
        """A speedL command; the last one sent within a period is the one that counts. Returns the
        twist after the speed clip."""
        clipped = self.clip_command(twist)
        self._latest = (clipped, min(float(acceleration), self.config.max_acceleration))
        return clipped.copy()

    def stop(self) -> None:
        """speedStop: pending commands are dropped and the TCP decelerates to rest at
        ``stop_deceleration`` from the next period on."""
        self._latest = (np.zeros(6), self.config.stop_deceleration)
        self._queue = deque([self._latest] * self.config.latency_periods)

    def halt(self, q: Array) -> None:
        """Protective stop: the joint reference freezes at ``q`` [rad] immediately."""
        self.reset(q)

    def begin_period(self, jacobian: Array, q: Array) -> None:
        """Advance the latency queue and the acceleration ramp; compute ``q̇*`` from ``J(q)``."""
        cfg = self.config
        self._queue.append(self._latest)
        self._active = self._queue.popleft()
        commanded, acc = self._active
        ang_acc = acc * cfg.max_angular_acceleration / cfg.max_acceleration
        tw = self.twist_active
        _ramp(tw, commanded, acc * cfg.period, ang_acc * cfg.period)
        qd = self.dls(jacobian, tw)
        self.qd_target = limit_joint_velocities(q, qd, cfg.joint_limit_margin)

    def period_references(self, dt: float, n: int) -> tuple[Array, Array, Array]:
        """The inner loop over ``n`` sub-steps of ``dt`` [s] at once (same exact solution as
        :meth:`substep`): (q_ref, q̇_ref, q̈_ref), each (n, 6), at the end of every sub-step."""
        key = (dt, n)
        if key != self._ref_key:  # t_k, τ (1 − e^(−t_k/τ)), e^(−t_k/τ) as (n, 1) columns
            tau = self.config.time_constant
            t = dt * np.arange(1, n + 1, dtype=float)[:, None]
            self._ref_cols = (t, tau * (1.0 - np.exp(-t / tau)), np.exp(-t / tau))
            self._ref_key = key
        t, gain, decay = self._ref_cols
        target, err0 = self.qd_target, self.qd - self.qd_target
        q = self.q_ref + t * target + gain * err0
        qd = target + decay * err0
        self.q_ref = q[-1]  # views: nothing writes into these arrays, each period makes new ones
        self.qd = qd[-1]
        return q, qd, (target - qd) * self._inv_tau

    def substep(self, dt: float) -> tuple[Array, Array, Array]:
        """Integrate the inner loop over ``dt`` [s]; returns (q_ref [rad], q̇_ref [rad/s],
        q̈_ref [rad/s²]) at the end of the sub-step."""
        tau = self.config.time_constant
        decay = math.exp(-dt / tau)
        err0 = self.qd - self.qd_target
        # exact solution of q̈ = (q̇* − q̇)/τ over dt with q̇* constant
        self.q_ref = self.q_ref + self.qd_target * dt + err0 * tau * (1.0 - decay)
        self.qd = self.qd_target + err0 * decay
        qdd = (self.qd_target - self.qd) / tau
        return self.q_ref, self.qd, qdd
