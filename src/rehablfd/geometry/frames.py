"""Rigid transforms (SE(3)) as 4x4 homogeneous matrices and frames built from points.

``T_a_b`` is frame b expressed in frame a: it maps coordinates in b to coordinates in a, so
``T_a_b @ T_b_c == T_a_c`` and ``p_a = T_a_b @ p_b`` (docs/conventions.md).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rehablfd.errors import ParameterError
from rehablfd.geometry import quaternion as quat

Array = NDArray[np.float64]


def transform(rotation: ArrayLike, translation: ArrayLike) -> Array:
    """Build ``T`` (4, 4) from a rotation matrix (3, 3) and a translation (3,) [m]."""
    t = np.eye(4)
    t[:3, :3] = np.asarray(rotation, dtype=float)
    t[:3, 3] = np.asarray(translation, dtype=float)
    return t


def from_pose(position: ArrayLike, q: ArrayLike) -> Array:
    """``T`` from a position [m] and a w-x-y-z quaternion."""
    return transform(quat.to_matrix(q), position)


def to_pose(t: ArrayLike) -> tuple[Array, Array]:
    """(position [m], w-x-y-z quaternion) of ``T``."""
    arr = np.asarray(t, dtype=float)
    return arr[:3, 3].copy(), quat.from_matrix(arr[:3, :3])


def invert(t: ArrayLike) -> Array:
    """``T_b_a`` from ``T_a_b`` (no general matrix inverse)."""
    arr = np.asarray(t, dtype=float)
    r = arr[:3, :3]
    out = np.eye(4)
    out[:3, :3] = r.T
    out[:3, 3] = -r.T @ arr[:3, 3]
    return out


def apply(t: ArrayLike, points: ArrayLike) -> Array:
    """Map points ``(..., 3)`` by ``T``: ``p_a = T_a_b @ p_b``."""
    arr = np.asarray(t, dtype=float)
    p = np.asarray(points, dtype=float)
    return p @ arr[:3, :3].T + arr[:3, 3]


def frame_from_points(
    origin: ArrayLike, x_towards: ArrayLike, plane_point: ArrayLike, name: str = "frame"
) -> Array:
    """A right-handed frame from three points.

    x points from ``origin`` to ``x_towards``; z is normal to the plane of the three points,
    ``z = x × (plane_point − origin)`` normalised; y = z × x. Raises :class:`ParameterError` when
    the points are (nearly) collinear or not finite.

    Returns ``T_parent_frame``: the frame expressed in the points' frame.
    """
    o = np.asarray(origin, dtype=float)
    a = np.asarray(x_towards, dtype=float)
    b = np.asarray(plane_point, dtype=float)
    if not (np.all(np.isfinite(o)) and np.all(np.isfinite(a)) and np.all(np.isfinite(b))):
        raise ParameterError(f"{name}: points contain NaN or inf")
    x = a - o
    nx = np.linalg.norm(x)
    if nx < 1e-6:
        raise ParameterError(f"{name}: the first two points coincide")
    x /= nx
    z = np.cross(x, b - o)
    nz = np.linalg.norm(z)
    if nz < 1e-6 * max(1.0, float(np.linalg.norm(b - o))):
        raise ParameterError(f"{name}: the three points are collinear")
    z /= nz
    y = np.cross(z, x)
    return transform(np.column_stack((x, y, z)), o)


def check_transform(t: ArrayLike, name: str = "transform", tol: float = 1e-6) -> Array:
    """Return ``t`` as a (4, 4) float array or raise if it is not a rigid transform."""
    arr = np.asarray(t, dtype=float)
    if arr.shape != (4, 4):
        raise ParameterError(f"{name}: expected shape (4, 4), got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ParameterError(f"{name}: contains NaN or inf")
    r = arr[:3, :3]
    if np.abs(r.T @ r - np.eye(3)).max() > tol or abs(np.linalg.det(r) - 1.0) > tol:
        raise ParameterError(f"{name}: rotation part is not a proper rotation")
    if np.abs(arr[3] - np.array([0.0, 0.0, 0.0, 1.0])).max() > tol:
        raise ParameterError(f"{name}: last row is not (0, 0, 0, 1)")
    return arr
