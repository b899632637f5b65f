"""Conversions at the UR boundary: UR poses (rotation vectors) ↔ w-x-y-z quaternions, and the
robot base frame ↔ the patient's body frame through a stored registration ``T_base_body``.

UR's conventions (ur_rtde 1.6.5, URScript manual):

* a pose is ``[x, y, z, rx, ry, rz]``: position [m] and rotation vector (axis · angle [rad]) of
  the TCP in the **base** frame (``getActualTCPPose``);
* a twist is ``[vx, vy, vz, wx, wy, wz]`` [m/s, rad/s], linear velocity of the TCP and angular
  velocity, both on **base** axes (``getActualTCPSpeed``, ``speedL``);
* the TCP wrench ``getActualTCPForce`` is ``[Fx, Fy, Fz, Tx, Ty, Tz]`` [N, N m] at the TCP, on
  **base** axes, with the payload compensated.

Inside the code (docs/conventions.md) orientations are w-x-y-z quaternions; these functions are
the only place that touches rotation vectors. Rotating twists and wrenches between frames whose
origins differ needs no lever-arm term here, because both are taken *at the TCP* and only their
axes change (``T_base_body`` is a fixed registration, not a moving frame).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rehablfd.errors import ParameterError
from rehablfd.geometry import quaternion as quat

Array = NDArray[np.float64]


def _vector(values: ArrayLike, n: int, name: str) -> Array:
    arr = np.asarray(values, dtype=float)
    if arr.shape != (n,):
        raise ParameterError(f"{name}: expected shape ({n},), got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ParameterError(f"{name}: contains NaN or inf")
    return arr


def pose_from_ur(ur_pose: ArrayLike | Sequence[float]) -> tuple[Array, Array]:
    """(position [m] (3,), w-x-y-z quaternion (4,)) of a UR pose ``[x, y, z, rx, ry, rz]``."""
    arr = _vector(ur_pose, 6, "UR pose")
    return arr[:3].copy(), quat.from_rotvec(arr[3:])


def ur_from_pose(position: ArrayLike, quaternion: ArrayLike) -> list[float]:
    """UR pose ``[x, y, z, rx, ry, rz]`` (a plain list, as ur_rtde expects) of a position [m] and a
    w-x-y-z quaternion; the rotation vector has angle in [0, π]."""
    p = _vector(position, 3, "position")
    q = quat.check_quaternion(quaternion)
    return [float(v) for v in np.concatenate([p, quat.to_rotvec(q)])]


def rotation_of(T_a_b: ArrayLike) -> Array:
    """Rotation part ``R_a_b`` (3, 3) of a homogeneous transform, checked to be 4×4."""
    arr = np.asarray(T_a_b, dtype=float)
    if arr.shape != (4, 4):
        raise ParameterError(f"transform: expected shape (4, 4), got {arr.shape}")
    return arr[:3, :3]


def twist_base_from_body(T_base_body: ArrayLike, twist_body: ArrayLike) -> Array:
    """A TCP twist (6,) [m/s, rad/s] on body axes → on base axes: ``v_base = R_base_body v_body``."""
    r = rotation_of(T_base_body)
    t = np.asarray(twist_body, dtype=float)
    return np.concatenate([r @ t[:3], r @ t[3:]])


def twist_body_from_base(T_base_body: ArrayLike, twist_base: ArrayLike) -> Array:
    """A TCP twist (6,) on base axes → on body axes: ``v_body = R_base_bodyᵀ v_base``."""
    r = rotation_of(T_base_body)
    t = np.asarray(twist_base, dtype=float)
    return np.concatenate([r.T @ t[:3], r.T @ t[3:]])


def wrench_body_from_base(T_base_body: ArrayLike, wrench_base: ArrayLike) -> Array:
    """The wrench at the TCP (6,) [N, N m] on base axes → on body axes (same rule as twists)."""
    return twist_body_from_base(T_base_body, wrench_base)


def pose_body_from_base(
    T_base_body: ArrayLike, position_base: ArrayLike, quaternion_base: ArrayLike
) -> tuple[Array, Array]:
    """The TCP pose in the body frame: ``T_body_tcp = T_base_body⁻¹ @ T_base_tcp``.

    Returns:
        (position [m] (3,), w-x-y-z quaternion (4,)) of the TCP in the body frame.
    """
    t = np.asarray(T_base_body, dtype=float)
    r = rotation_of(t)
    p = r.T @ (np.asarray(position_base, dtype=float) - t[:3, 3])
    q = quat.multiply(quat.conjugate(quat.from_matrix(r)), quaternion_base)
    return p, q


def pose_base_from_body(
    T_base_body: ArrayLike, position_body: ArrayLike, quaternion_body: ArrayLike
) -> tuple[Array, Array]:
    """The TCP pose in the base frame: ``T_base_tcp = T_base_body @ T_body_tcp``."""
    t = np.asarray(T_base_body, dtype=float)
    r = rotation_of(t)
    p = r @ np.asarray(position_body, dtype=float) + t[:3, 3]
    q = quat.multiply(quat.from_matrix(r), quaternion_body)
    return p, q
