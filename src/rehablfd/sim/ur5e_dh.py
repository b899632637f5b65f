"""UR5e kinematics from Universal Robots' published DH parameters (pure numpy).

Source: Universal Robots, "DH parameters for calculations of kinematics and dynamics"
(UR5e row): standard (distal) DH convention ``T_i = Rz(θ_i) Tz(d_i) Tx(a_i) Rx(α_i)``.

The simulated robot (:mod:`rehablfd.sim.scene`) takes Menagerie's UR5e and moves its bodies to
these numbers (Menagerie rounds them to the millimetre); tests check that the simulator's flange
matches :func:`fk_flange` to ≤ 1 mm.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

Array = NDArray[np.float64]

#: link lengths a_i [m]
DH_A: tuple[float, ...] = (0.0, -0.425, -0.3922, 0.0, 0.0, 0.0)
#: link offsets d_i [m]
DH_D: tuple[float, ...] = (0.1625, 0.0, 0.0, 0.1333, 0.0997, 0.0996)
#: link twists α_i [rad]
DH_ALPHA: tuple[float, ...] = (np.pi / 2, 0.0, 0.0, np.pi / 2, -np.pi / 2, 0.0)
#: link masses [kg] (same source)
DH_MASS: tuple[float, ...] = (3.761, 8.058, 2.846, 1.37, 1.3, 0.365)

JOINT_NAMES: tuple[str, ...] = (
    "shoulder_pan_joint",
    "shoulder_lift_joint",
    "elbow_joint",
    "wrist_1_joint",
    "wrist_2_joint",
    "wrist_3_joint",
)
#: joint position limits [rad] (UR5e: ±360° everywhere, the elbow ±180° in practice)
JOINT_LIMITS: tuple[tuple[float, float], ...] = (
    (-2 * np.pi, 2 * np.pi),
    (-2 * np.pi, 2 * np.pi),
    (-np.pi, np.pi),
    (-2 * np.pi, 2 * np.pi),
    (-2 * np.pi, 2 * np.pi),
    (-2 * np.pi, 2 * np.pi),
)
#: joint speed limits [rad/s] (UR5e datasheet: 180°/s on every joint)
JOINT_SPEED_LIMITS: tuple[float, ...] = (np.pi,) * 6
#: joint torque limits [N m] (size 3 for the first three joints, size 1 for the wrists)
JOINT_TORQUE_LIMITS: tuple[float, ...] = (150.0, 150.0, 150.0, 28.0, 28.0, 28.0)


def dh_transform(theta: float, d: float, a: float, alpha: float) -> Array:
    """One standard-DH link transform ``T_{i-1}_{i}`` (4, 4)."""
    ct, st = np.cos(theta), np.sin(theta)
    ca, sa = np.cos(alpha), np.sin(alpha)
    return np.array(
        [
            [ct, -st * ca, st * sa, a * ct],
            [st, ct * ca, -ct * sa, a * st],
            [0.0, sa, ca, d],
            [0.0, 0.0, 0.0, 1.0],
        ]
    )


def fk_flange(q: ArrayLike) -> Array:
    """``T_base_flange`` (4, 4) for joint angles ``q`` (6,) [rad]."""
    qs = np.asarray(q, dtype=float)
    if qs.shape != (6,):
        raise ValueError(f"expected shape (6,), got {qs.shape}")
    t = np.eye(4)
    for i in range(6):
        t = t @ dh_transform(qs[i], DH_D[i], DH_A[i], DH_ALPHA[i])
    return t
