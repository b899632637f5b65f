"""Kinematics of the synthetic person: joint centres from body dimensions and arm angles.

Pure numpy. Everything is computed in the **person frame** ``P``: origin on the floor between
the feet, x to the person's right, y forward (anterior), z up. With an upright, untwisted trunk
the body frame of docs/conventions.md has the orientation of ``P`` (shoulders and hips lie in the
plane y = 0), so the joint angles below are exactly the anatomical angles of
docs/perception_data.md.

Arm chain (side-normalised: computed for a right arm; a left arm is its mirror image x -> -x)::

    R_humerus = R_y(-abduction) @ R_x(flexion) @ R_z(-rotation)
    elbow     = shoulder + l_upper * R_humerus @ (0, 0, -1)
    wrist     = elbow + l_fore * R_humerus @ (0, sin e, -cos e)            e = elbow flexion
    n0        = R_humerus @ (0, cos e, sin e)      thumb-side direction across the knuckles
    n         = R(-f, pronation) @ n0                (pronation turns about -f; f = forearm axis)

so 0 for every angle is the arm hanging, elbow straight, thumb forward (hand in neutral).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from rehablfd.errors import ParameterError
from rehablfd.patients.arm_model import arm_axes, humerus_rotation

Array = NDArray[np.float64]

#: names of the joint centres saved in the ground truth, in this order
KEYPOINTS: tuple[str, ...] = (
    "left_shoulder",
    "right_shoulder",
    "left_elbow",
    "right_elbow",
    "left_wrist",
    "right_wrist",
    "left_hip",
    "right_hip",
    "left_index_mcp",
    "right_index_mcp",
    "left_pinky_mcp",
    "right_pinky_mcp",
)


@dataclass(frozen=True)
class BodyShape:
    """Dimensions of the synthetic person [m].

    ``limb_length`` is shoulder -> wrist (upper arm + forearm), the paper's L; it is split in
    ``upper_arm_fraction`` (0.545: 0.30 m + 0.25 m for L = 0.55 m).
    """

    limb_length: float = 0.55
    upper_arm_fraction: float = 0.545
    shoulder_half_width: float = 0.18
    hip_half_width: float = 0.09
    hip_height: float = 0.95
    trunk_length: float = 0.50
    thigh_length: float = 0.45
    shank_length: float = 0.42
    #: wrist -> index / pinky MCP along the hand, and across it (thumb side +) [m]
    index_mcp_offset: tuple[float, float] = (0.090, 0.027)
    pinky_mcp_offset: tuple[float, float] = (0.082, -0.027)
    #: size of the rendered hand relative to an adult's (palm 9 cm long, 8.4 cm wide)
    hand_scale: float = 1.0

    @classmethod
    def proportional(cls, limb_length: float) -> BodyShape:
        """A person whose every length scales with ``limb_length`` [m] (0.55 m = the defaults).

        A longer-armed person is taller: trunk, shoulder and hip widths, legs and hand grow in
        proportion, as in anthropometric tables (segment length = fraction of stature).
        """
        s = limb_length / 0.55
        d = cls()
        return cls(
            limb_length=limb_length,
            shoulder_half_width=d.shoulder_half_width * s,
            hip_half_width=d.hip_half_width * s,
            hip_height=d.hip_height * s,
            trunk_length=d.trunk_length * s,
            thigh_length=d.thigh_length * s,
            shank_length=d.shank_length * s,
            index_mcp_offset=(d.index_mcp_offset[0] * s, d.index_mcp_offset[1] * s),
            pinky_mcp_offset=(d.pinky_mcp_offset[0] * s, d.pinky_mcp_offset[1] * s),
            hand_scale=s,
        )

    def __post_init__(self) -> None:
        if not 0.3 <= self.limb_length <= 0.9:
            raise ParameterError(f"limb_length must be in [0.3, 0.9] m, got {self.limb_length}")
        if not 0.3 <= self.upper_arm_fraction <= 0.7:
            raise ParameterError(
                f"upper_arm_fraction must be in [0.3, 0.7], got {self.upper_arm_fraction}"
            )

    @property
    def upper_arm_length(self) -> float:
        """Shoulder -> elbow joint centre [m]."""
        return self.limb_length * self.upper_arm_fraction

    @property
    def forearm_length(self) -> float:
        """Elbow -> wrist joint centre [m]."""
        return self.limb_length * (1.0 - self.upper_arm_fraction)

    @property
    def shoulder_height(self) -> float:
        return self.hip_height + self.trunk_length


@dataclass(frozen=True)
class ArmAngles:
    """Anatomical arm angles [rad] (docs/perception_data.md); all 0 = hanging, straight, thumb forward."""

    shoulder_abduction: float = 0.0
    shoulder_flexion: float = 0.0
    shoulder_rotation: float = 0.0
    elbow_flexion: float = 0.0
    forearm_pronation: float = 0.0
    #: the humerus as the arm model's (plane of elevation, elevation, axial rotation) [deg]
    #: (rehablfd.patients.arm_model); when given, it replaces the three shoulder angles above,
    #: whose Euler chain locks at 90° of flexion
    humerus_deg: tuple[float, float, float] | None = None


def rot_x(a: float) -> Array:
    c, s = np.cos(a), np.sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def rot_y(a: float) -> Array:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def rot_z(a: float) -> Array:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def rot_axis(axis: Array, a: float) -> Array:
    """Rotation by ``a`` [rad] about the unit ``axis`` (Rodrigues)."""
    k = np.asarray(axis, dtype=float)
    kx = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    return np.eye(3) + np.sin(a) * kx + (1.0 - np.cos(a)) * (kx @ kx)


@dataclass(frozen=True)
class ArmPoints:
    """Points of one arm in the person frame [m], plus the hand axes (unit vectors)."""

    shoulder: Array
    elbow: Array
    wrist: Array
    index_mcp: Array
    pinky_mcp: Array
    #: forearm axis (elbow -> wrist), thumb-side direction across the knuckles, and their cross
    #: product f x n (dorsal for the right hand, palmar for the left)
    hand_x: Array
    hand_y: Array
    hand_z: Array


def arm_points(shape: BodyShape, angles: ArmAngles, side: str) -> ArmPoints:
    """Joint centres of the ``side`` ('right' | 'left') arm for ``angles``, person frame [m]."""
    if side not in ("right", "left"):
        raise ParameterError(f"side must be 'right' or 'left', got {side!r}")
    if angles.humerus_deg is not None:
        r_h = humerus_rotation(*angles.humerus_deg)
    else:
        r_h = (
            rot_y(-angles.shoulder_abduction)
            @ rot_x(angles.shoulder_flexion)
            @ rot_z(-angles.shoulder_rotation)
        )
    shoulder = np.array([shape.shoulder_half_width, 0.0, shape.shoulder_height])
    u, f, n = arm_axes(r_h, angles.elbow_flexion, angles.forearm_pronation)
    elbow = shoulder + shape.upper_arm_length * u
    wrist = elbow + shape.forearm_length * f
    index = wrist + shape.index_mcp_offset[0] * f + shape.index_mcp_offset[1] * n
    pinky = wrist + shape.pinky_mcp_offset[0] * f + shape.pinky_mcp_offset[1] * n
    z = np.cross(f, n)
    pts = [shoulder, elbow, wrist, index, pinky, f, n, z]
    if side == "left":
        mirror = np.array([-1.0, 1.0, 1.0])
        pts = [p * mirror for p in pts]
        pts[7] = np.cross(pts[5], pts[6])  # keep (x, y, z) right-handed after the mirror
    return ArmPoints(*pts)


def trunk_points(shape: BodyShape) -> dict[str, Array]:
    """Shoulders, hips, neck, head centre, knees and ankles in the person frame [m]."""
    sh, hh, zs, zh = (
        shape.shoulder_half_width,
        shape.hip_half_width,
        shape.shoulder_height,
        shape.hip_height,
    )
    knee_z = zh - shape.thigh_length
    ankle_z = knee_z - shape.shank_length
    return {
        "left_shoulder": np.array([-sh, 0.0, zs]),
        "right_shoulder": np.array([sh, 0.0, zs]),
        "left_hip": np.array([-hh, 0.0, zh]),
        "right_hip": np.array([hh, 0.0, zh]),
        "neck": np.array([0.0, 0.0, zs + 0.06]),
        "head": np.array([0.0, 0.01, zs + 0.20]),
        "left_knee": np.array([-hh - 0.01, 0.0, knee_z]),
        "right_knee": np.array([hh + 0.01, 0.0, knee_z]),
        "left_ankle": np.array([-hh - 0.01, 0.0, ankle_z]),
        "right_ankle": np.array([hh + 0.01, 0.0, ankle_z]),
    }
