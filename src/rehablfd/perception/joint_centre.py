"""The exercising shoulder's glenohumeral (GH) joint centre as a point fixed in the trunk, fitted
over the whole clip from the elbow's motion: a functional joint centre (pure numpy).

The shoulder keypoint's depth is its skin's depth plus a constant surface-to-joint offset, so
its place along the viewing ray, and with it the body frame's origin, moves with the view (the
same motion at another trunk yaw lies some centimetres further forward or back, issue 16). The
GH centre itself is fixed in the trunk, and the elbow moves on a sphere about it whose radius is
the upper arm's length (the sphere fit of the biomechanics literature; Ehrig et al. 2006,
J. Biomech. 39: 2798). With the elbow expressed in the trunk's frame (minus the trunk-carried
point, turned by the body frame's rotation), the centre ``c`` and the radius ``r`` minimise one
regularised least-squares problem::

    sum_i w ((|q_i - c| - r) / s_r)^2      elbow i on the sphere
    + ((r - L) / s_L)^2                    the radius near the upper arm's measured length L
    + (|c - c0| / s_0)^2                   the prior: today's origin, in the trunk frame

(``w``: a frame's share of an independent sample; the keypoints are low-passed). Across the
humerus the sphere fixes the centre only in the directions the humerus sweeps through: where it
barely moves (elbow flexion, rotation with the arm at the side) the sphere is ill-posed across
it and its radial direction only repeats the bone length measured from the same shoulder. So
below ``min_spread_deg`` of humerus directions (:func:`humerus_spread_deg`) the sphere is not
used and the centre is the prior; above it the Gauss-Newton normal equations weigh the sphere
against the prior direction by direction (the prior decides where the sweep gives nothing,
e.g. along the normal of a planar arc).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from rehablfd.errors import ParameterError

Array = NDArray[np.float64]


@dataclass(frozen=True)
class JointCentreParams:
    """Spreads of the functional centre's terms (module docstring)."""

    #: the elbow's distance from the centre against the sphere's radius [m] (its placement error)
    sigma_radius_m: float = 0.015
    #: the sphere's radius against the upper arm's measured length [m]
    sigma_length_m: float = 0.02
    #: the prior, today's origin, per axis [m]
    sigma_prior_m: float = 0.03
    #: humerus directions spread less than this [deg]: the sphere is ill-posed and not used
    min_spread_deg: float = 10.0
    #: Gauss-Newton iterations (the problem is 4-dimensional; it converges in a few)
    iterations: int = 20

    def __post_init__(self) -> None:
        for name in ("sigma_radius_m", "sigma_length_m", "sigma_prior_m"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v > 0):
                raise ParameterError(f"JointCentreParams.{name} must be > 0 m, got {v}")
        if not (np.isfinite(self.min_spread_deg) and 0 <= self.min_spread_deg < 90):
            raise ParameterError(
                f"JointCentreParams.min_spread_deg must be in [0, 90), got {self.min_spread_deg}"
            )
        if self.iterations < 1:
            raise ParameterError(
                f"JointCentreParams.iterations must be >= 1, got {self.iterations}"
            )


@dataclass(frozen=True)
class CentreFit:
    """The fitted centre and what decided it."""

    centre: Array  # (3,) [m], the frame of the inputs
    radius_m: float  # the sphere's radius [m] (the prior length where the sphere is not used)
    spread_deg: float  # humerus directions' spread about the prior centre [deg]
    sphere_used: bool  # False: the spread was below min_spread_deg (or too few elbows)
    #: the sphere's information on the centre (without the prior) along its eigenvectors, as a
    #: standard deviation [m], best first (inf: nothing but the prior there)
    data_sigma_m: Array


def humerus_spread_deg(elbows: Array, centre: Array) -> float:
    """The spread [deg] of the humerus directions ``elbows - centre`` (n, 3) [m]: the arcsine of
    the square root of the second eigenvalue of the unit directions' scatter matrix.

    0 for a humerus that does not move; an arc of angle ``a`` in one plane gives about
    ``a / (2 sqrt 3)`` (the directions' RMS angle about their mean), a cone of half-angle ``b``
    about ``b / sqrt 2``. The sphere fixes the centre across the humerus only in the directions
    the humerus moves through."""
    e = np.asarray(elbows, dtype=float)
    d = e - np.asarray(centre, dtype=float)[None]
    n = np.linalg.norm(d, axis=1)
    ok = np.isfinite(n) & (n > 1e-9)
    if ok.sum() < 2:
        return 0.0
    u = d[ok] / n[ok, None]
    lam = np.linalg.eigvalsh(u.T @ u / len(u))  # ascending
    return float(np.degrees(np.arcsin(np.sqrt(np.clip(lam[1], 0.0, 1.0)))))


def fit_joint_centre(
    elbows: Array, length_m: float, prior: Array, params: JointCentreParams, weight: float = 1.0
) -> CentreFit:
    """The GH centre (module docstring) from the elbow's positions ``elbows`` (n, 3) [m] in a
    frame fixed in the trunk, the upper arm's length ``length_m`` [m] and the ``prior`` centre
    (3,) [m] in that frame. ``weight`` in (0, 1]: each frame's share of an independent sample.
    NaN rows of ``elbows`` are skipped."""
    if not (np.isfinite(length_m) and length_m > 0):
        raise ParameterError(f"the upper arm's length must be > 0 m, got {length_m}")
    c0 = np.asarray(prior, dtype=float).reshape(3)
    if not np.all(np.isfinite(c0)):
        raise ParameterError("the prior joint centre is not finite")
    if not (0 < weight <= 1):
        raise ParameterError(f"weight must be in (0, 1], got {weight}")
    e = np.asarray(elbows, dtype=float).reshape(-1, 3)
    e = e[np.all(np.isfinite(e), axis=1)]
    spread = humerus_spread_deg(e, c0)
    use_sphere = len(e) >= 4 and spread >= params.min_spread_deg
    x = np.concatenate((c0, [length_m]))
    data_h = np.zeros((3, 3))
    if use_sphere:
        ws = np.sqrt(weight) / params.sigma_radius_m
        prior_h = np.diag([1.0 / params.sigma_prior_m**2] * 3 + [1.0 / params.sigma_length_m**2])
        target = np.concatenate((c0, [length_m]))
        for _ in range(params.iterations):
            d = e - x[:3]
            dist = np.linalg.norm(d, axis=1)
            u = d / np.maximum(dist, 1e-9)[:, None]
            res = ws * (dist - x[3])
            jac = -ws * np.column_stack((u, np.ones(len(e))))
            step = np.linalg.solve(jac.T @ jac + prior_h, -(jac.T @ res + prior_h @ (x - target)))
            x = x + step
            if np.max(np.abs(step)) < 1e-7:
                break
        d = e - x[:3]
        u = d / np.maximum(np.linalg.norm(d, axis=1), 1e-9)[:, None]
        data_h = ws**2 * (u.T @ u)
    lam = np.linalg.eigvalsh(data_h)[::-1]
    data_sigma = np.full(3, np.inf)
    data_sigma[lam > 1e-6] = 1.0 / np.sqrt(lam[lam > 1e-6])
    return CentreFit(
        centre=x[:3].copy(),
        radius_m=float(x[3]),
        spread_deg=spread,
        sphere_used=bool(use_sphere),
        data_sigma_m=data_sigma,
    )


def to_trunk(points: Array, anchor: Array, rotations: Array) -> Array:
    """Camera-frame points (n, 3) [m] in the trunk's frame: ``R_i^T (p_i - a_i)`` with the trunk's
    carried point ``anchor`` (n, 3) and the body frame's ``rotations`` (n, 3, 3)."""
    return np.einsum("nji,nj->ni", rotations, np.asarray(points, dtype=float) - anchor)


def from_trunk(centre: Array, anchor: Array, rotations: Array) -> Array:
    """The trunk-frame point ``centre`` (3,) [m] in the camera frame, per frame (n, 3)."""
    return anchor + np.einsum("nij,j->ni", rotations, np.asarray(centre, dtype=float))
