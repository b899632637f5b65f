"""The numerical core of the Cartesian DMP: basis, forcing-term targets, integration.

Pure functions on arrays, no validation (done by :class:`rehablfd.learning.dmp.CartesianDMP`).

Notation (Ijspeert et al. 2013, Neural Comput. 25(2); Ude et al. 2014, ICRA):

==========  ========  ===============================================  ========
code        paper     meaning                                          unit
==========  ========  ===============================================  ========
``tau``     τ         temporal scaling, the demonstration's duration   s
``alpha_s`` α_x       canonical decay, ``s(t) = exp(-alpha_s t / tau)``  –
``alpha_z`` α_z       spring-damper gain of the transformation system   –
``beta_z``  β_z       spring gain (β_z = α_z / 4: critically damped)    –
``centers`` c_i       basis centres in the phase                        –
``widths``  h_i       basis widths                                      –
``y, v``    y, ẏ      normalised position and its time derivative       1, 1/s
``q, w``    q, ω      orientation (w-x-y-z) and angular velocity         –, rad/s
==========  ========  ===============================================  ========

Transformation systems, as implemented (the form of movement_primitives' ``CartesianDMP``, i.e.
Ijspeert et al. 2013 eq. 2.1–2.3 without the ``(g - y0)`` amplitude factor, and Ude et al. 2014
eq. 16–18 for the orientation with ``η = τ ω`` and without the ``D_o`` scaling)::

    τ² ÿ = α_z (β_z (g − y) − τ ẏ) + f_p(s)
    τ² ω̇ = α_z (β_z · 2 log(g_q ⊗ q̄) − τ ω) + f_o(s),     q̇ = ½ (0, ω) ⊗ q
    f(s) = s · Σ_i ψ_i(s) w_i / Σ_i ψ_i(s),               ψ_i(s) = exp(−h_i (s − c_i)²)

``ω`` is expressed in the fixed (body) frame, hence the left product. ``2 log`` is taken on S³
**without** flipping ``g ⊗ q̄`` to the short way (rotation angle in ``[0, 2π)``): the demonstration
and the integrated ``q`` are sign-continuous, so the error stays on one continuous branch. The
short-way rotation vector (movement_primitives, pytransform3d's compact axis-angle) jumps by 2π
where the error to the goal crosses 180°, and a rollout that crosses that surface at a slightly
different time than the demonstration then diverges (56° RMS on a random demo in our tests). Without the amplitude
factor the position system is linear in ``(y0, g, w)``: scaling all three by ``c`` scales the
path by ``c`` exactly (limb-length scaling), and moving the start by ``δ0`` and the goal by
``δg`` moves each point of the path by ``a(t) δ0 + (1 − a(t)) δg`` with ``a`` the spring-damper's
step response, ``1 → 0`` — a blend of two translations that does not distort the shape.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from rehablfd.geometry import quaternion as quat

Array = NDArray[np.float64]


def basis(n_basis: int, alpha_s: float, overlap: float) -> tuple[Array, Array]:
    """Centres and widths of the Gaussian basis in the phase.

    Centres are equally spaced in time, ``c_i = exp(−α_s i / (N − 1))``; each width is chosen so
    that ``ψ_i(c_{i+1}) = overlap`` (``h_i = −ln(overlap) / (c_{i+1} − c_i)²``, the last width
    repeats the previous one) — the choice of movement_primitives' ``ForcingTerm``.
    """
    centers = np.exp(-alpha_s * np.arange(n_basis) / (n_basis - 1))
    widths = np.empty(n_basis)
    widths[:-1] = -math.log(overlap) / np.diff(centers) ** 2
    widths[-1] = widths[-2]
    return centers, widths


def design_matrix(phases: Array, centers: Array, widths: Array) -> Array:
    """``X[k, i] = s_k ψ_i(s_k) / Σ_j ψ_j(s_k)``, shape ``(n, N)``, so ``f(s) = X @ w``."""
    logits = -widths[None, :] * (phases[:, None] - centers[None, :]) ** 2
    logits -= logits.max(axis=1, keepdims=True)  # normalised weights: shift-invariant, no underflow
    psi = np.exp(logits)
    return phases[:, None] * psi / psi.sum(axis=1, keepdims=True)


def position_targets(times: Array, y: Array, tau: float, alpha_z: float, beta_z: float) -> Array:
    """Forcing values the position system must produce to follow ``y(t)`` (inverse of eq. 2.1).

    ``F = τ² ÿ − α_z (β_z (g − y) − τ ẏ)``, derivatives by finite differences over the
    (possibly non-uniform) times; the final velocity and acceleration are set to zero (the
    movement ends at rest), as in movement_primitives.
    """
    v = np.gradient(y, times, axis=0)
    v[-1] = 0.0
    a = np.gradient(v, times, axis=0)
    a[-1] = 0.0
    return tau**2 * a - alpha_z * (beta_z * (y[-1] - y) - tau * v)


def angular_velocities(times: Array, q: Array) -> Array:
    """Fixed-frame angular velocity [rad/s] of a sign-continuous quaternion series.

    Central differences ``ω_k = rotvec(q_{k+1} q̄_{k−1}) / (t_{k+1} − t_{k−1})``, one-sided at
    the ends (pytransform3d's ``quaternion_gradient`` on non-uniform times).
    """
    w = np.empty((q.shape[0], 3))
    w[1:-1] = (
        quat.to_rotvec(quat.multiply(q[2:], quat.conjugate(q[:-2])))
        / (times[2:] - times[:-2])[:, None]
    )
    w[0] = quat.to_rotvec(quat.multiply(q[1], quat.conjugate(q[0]))) / (times[1] - times[0])
    w[-1] = quat.to_rotvec(quat.multiply(q[-1], quat.conjugate(q[-2]))) / (times[-1] - times[-2])
    return w


def orientation_targets(times: Array, q: Array, tau: float, alpha_z: float, beta_z: float) -> Array:
    """Forcing values of the orientation system (inverse of Ude et al. 2014 eq. 16).

    ``F = τ² ω̇ − α_z (β_z 2 log(g ⊗ q̄) − τ ω)``, final ω and ω̇ set to zero.
    """
    w = angular_velocities(times, q)
    w[-1] = 0.0
    dw = np.gradient(w, times, axis=0)
    dw[-1] = 0.0
    err = 2.0 * quat.log(quat.multiply(q[-1][None, :], quat.conjugate(q)))  # no hemisphere flip
    return tau**2 * dw - alpha_z * (beta_z * err - tau * w)


def ridge_fit(x: Array, targets: Array, regularisation: float) -> Array:
    """Weights ``W = argmin ‖X W − F‖² + λ ‖W‖²`` (normal equations, Cholesky-free solve)."""
    gram = x.T @ x + regularisation * np.eye(x.shape[1])
    return np.linalg.solve(gram, x.T @ targets)


def fine_grid(times: Array, h_max: float) -> tuple[Array, Array]:
    """Integration grid holding every requested time, steps ``<= h_max`` (within 1 %).

    Returns the grid and the indices of the requested times in it. The 1 % slack keeps 2000
    knots over τ at one step per knot interval when ``h_max = τ / 2000``.
    """
    steps = np.maximum(1, np.ceil(np.diff(times) / h_max - 0.01)).astype(int)
    idx = np.concatenate(([0], np.cumsum(steps)))
    interval = np.repeat(np.arange(steps.shape[0]), steps)  # the interval of each grid point
    frac = (np.arange(idx[-1]) - idx[interval]) / steps[interval]
    grid = np.empty(idx[-1] + 1)
    grid[:-1] = times[interval] + frac * np.diff(times)[interval]
    grid[idx] = times  # requested times exactly
    return grid, idx


def _deriv(
    state: list[float],
    fp: list[float],
    fo: list[float],
    goal: tuple[float, ...],
    gains: tuple[float, float, float],
) -> list[float]:
    """Time derivative of the 13-float state ``(y, v, q, w)`` (plain floats, no numpy calls)."""
    y0, y1, y2, v0, v1, v2, qw, qx, qy, qz, w0, w1, w2 = state
    gx, gy, gz, hw, hx, hy, hz = goal
    az, bz, tau = gains
    inv_t2 = 1.0 / (tau * tau)
    # error rotation g ⊗ q̄ and its rotation vector 2 log(.)
    ew = hw * qw + hx * qx + hy * qy + hz * qz
    ex = -hw * qx + hx * qw - hy * qz + hz * qy
    ey = -hw * qy + hx * qz + hy * qw - hz * qx
    ez = -hw * qz - hx * qy + hy * qx + hz * qw
    # no hemisphere flip: 2 log on S³ is continuous along the integrated q (see module docstring)
    nv = math.sqrt(ex * ex + ey * ey + ez * ez)
    k = 2.0 * math.atan2(nv, ew) / nv if nv > 1e-12 else 2.0
    return [
        v0,
        v1,
        v2,
        (az * (bz * (gx - y0) - tau * v0) + fp[0]) * inv_t2,
        (az * (bz * (gy - y1) - tau * v1) + fp[1]) * inv_t2,
        (az * (bz * (gz - y2) - tau * v2) + fp[2]) * inv_t2,
        0.5 * (-w0 * qx - w1 * qy - w2 * qz),
        0.5 * (w0 * qw + w1 * qz - w2 * qy),
        0.5 * (-w0 * qz + w1 * qw + w2 * qx),
        0.5 * (w0 * qy - w1 * qx + w2 * qw),
        (az * (bz * k * ex - tau * w0) + fo[0]) * inv_t2,
        (az * (bz * k * ey - tau * w1) + fo[1]) * inv_t2,
        (az * (bz * k * ez - tau * w2) + fo[2]) * inv_t2,
    ]


def integrate(
    grid: Array,
    forcing: Array,
    start: Array,
    goal: Array,
    gains: tuple[float, float, float],
    start_rates: Array,
) -> Array:
    """Classical RK4 over ``grid``; the quaternion is renormalised each step.

    Parameters
    ----------
    grid : (m,) [s] integration times.
    forcing : (2 m − 1, 6) forcing values ``(f_p, f_o)`` at the grid times and the midpoints
        (even rows: grid times, odd rows: midpoints).
    start, goal : (7,) normalised position and w-x-y-z quaternion.
    gains : ``(alpha_z, beta_z, tau)``.
    start_rates : (6,) initial ``(ẏ, ω)`` [1/s, rad/s] (the demonstration's).

    Returns
    -------
    (m, 13) states ``(y, v, q, w)`` at the grid times.
    """
    out = np.empty((grid.shape[0], 13))
    state = [*start[:3], *start_rates[:3], *start[3:], *start_rates[3:]]
    g = tuple(float(v) for v in goal)
    out[0] = state
    fps, fos = forcing[:, :3].tolist(), forcing[:, 3:].tolist()
    for k in range(grid.shape[0] - 1):
        h = float(grid[k + 1] - grid[k])
        f0, f1, f2 = 2 * k, 2 * k + 1, 2 * k + 2
        k1 = _deriv(state, fps[f0], fos[f0], g, gains)
        k2 = _deriv([s + 0.5 * h * d for s, d in zip(state, k1)], fps[f1], fos[f1], g, gains)
        k3 = _deriv([s + 0.5 * h * d for s, d in zip(state, k2)], fps[f1], fos[f1], g, gains)
        k4 = _deriv([s + h * d for s, d in zip(state, k3)], fps[f2], fos[f2], g, gains)
        state = [
            s + h / 6.0 * (a + 2.0 * b + 2.0 * c + d)
            for s, a, b, c, d in zip(state, k1, k2, k3, k4)
        ]
        n = math.sqrt(state[6] ** 2 + state[7] ** 2 + state[8] ** 2 + state[9] ** 2)
        state[6:10] = [c / n for c in state[6:10]]
        out[k + 1] = state
    return out
