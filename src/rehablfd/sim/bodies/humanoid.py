"""The synthetic person as a list of coloured primitives (capsules, spheres, ellipsoids, boxes).

Shapes are placed from the joint centres of :mod:`~rehablfd.sim.bodies.skeleton`, so the
rendered surface lies in front of each joint centre by a realistic soft-tissue depth: 5.5 cm at
the shoulder (deltoid sphere), about 4 cm at the elbow, 2.1 to 3.2 cm at the wrist (flattened distal forearm). The head has a
face (eyes, brows, nose, mouth, ears, hair) and each hand a palm, four two-segment fingers and a
thumb, which the MediaPipe pose and hand models need to find a person and a hand.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from rehablfd.sim.bodies.skeleton import ArmPoints, BodyShape, trunk_points

Array = NDArray[np.float64]
RGBA = tuple[float, float, float, float]


@dataclass(frozen=True)
class Palette:
    """Colours of skin and clothes (RGBA in [0, 1])."""

    skin: RGBA = (0.87, 0.67, 0.55, 1.0)
    shirt: RGBA = (0.18, 0.33, 0.62, 1.0)
    trousers: RGBA = (0.20, 0.20, 0.26, 1.0)
    hair: RGBA = (0.17, 0.11, 0.07, 1.0)
    shoes: RGBA = (0.08, 0.08, 0.08, 1.0)


SECOND_PERSON_PALETTE = Palette(
    skin=(0.62, 0.45, 0.34, 1.0), shirt=(0.62, 0.20, 0.18, 1.0), trousers=(0.30, 0.26, 0.20, 1.0)
)
_WHITE: RGBA = (0.95, 0.95, 0.95, 1.0)
_DARK: RGBA = (0.10, 0.07, 0.05, 1.0)
_LIPS: RGBA = (0.70, 0.35, 0.33, 1.0)


@dataclass(frozen=True)
class Part:
    """One primitive: MuJoCo geom ``kind`` with MuJoCo ``size``, pose in the person frame."""

    name: str
    kind: str
    size: tuple[float, ...]
    rgba: RGBA
    pos: Array
    rot: Array


def _frame_with_z(z: Array) -> Array:
    """A rotation whose third column is the unit vector ``z``."""
    z = z / np.linalg.norm(z)
    helper = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = np.cross(helper, z)
    x /= np.linalg.norm(x)
    return np.column_stack((x, np.cross(z, x), z))


def capsule(name: str, a: Array, b: Array, radius: float, rgba: RGBA) -> Part:
    """Capsule of ``radius`` [m] whose axis runs from point ``a`` to point ``b`` [m]."""
    d = np.asarray(b, float) - np.asarray(a, float)
    length = float(np.linalg.norm(d))
    return Part(
        name, "capsule", (radius, max(length / 2.0, 1e-4)), rgba, (a + b) / 2.0, _frame_with_z(d)
    )


def _fixed(name: str, kind: str, size: tuple[float, ...], rgba: RGBA, pos: Array) -> Part:
    return Part(name, kind, size, rgba, np.asarray(pos, float), np.eye(3))


def trunk_parts(shape: BodyShape, pal: Palette) -> list[Part]:
    """Torso, pelvis, legs, neck and head with a face; person frame."""
    p = trunk_points(shape)
    zs, zh = shape.shoulder_height, shape.hip_height
    head = p["head"]
    hx, hy = 0.075, 0.09
    parts = [
        _fixed(
            "torso",
            "box",
            (shape.shoulder_half_width - 0.04, 0.10, (zs - zh - 0.06) / 2),
            pal.shirt,
            np.array([0.0, -0.005, (zs + zh + 0.04) / 2]),
        ),
        capsule(
            "shoulder_line",
            p["left_shoulder"] * [0.65, 1, 1] + [0, -0.01, -0.015],
            p["right_shoulder"] * [0.65, 1, 1] + [0, -0.01, -0.015],
            0.065,
            pal.shirt,
        ),
        capsule(
            "pelvis",
            p["left_hip"] + [0, 0, 0.03],
            p["right_hip"] + [0, 0, 0.03],
            0.10,
            pal.trousers,
        ),
        capsule(
            "neck", np.array([0, -0.005, zs - 0.02]), p["neck"] + [0, 0, 0.03], 0.048, pal.skin
        ),
        _fixed("head", "ellipsoid", (hx, hy, 0.108), pal.skin, head),
        _fixed(
            "hair", "ellipsoid", (hx + 0.007, hy + 0.004, 0.085), pal.hair, head + [0, -0.018, 0.04]
        ),
        _fixed("nose", "ellipsoid", (0.011, 0.016, 0.02), pal.skin, head + [0, hy - 0.004, -0.012]),
        capsule(
            "mouth",
            head + [-0.022, hy - 0.012, -0.05],
            head + [0.022, hy - 0.012, -0.05],
            0.006,
            _LIPS,
        ),
    ]
    for side, sx in (("left", -1.0), ("right", 1.0)):
        eye = head + [sx * 0.031, hy - 0.018, 0.018]
        parts += [
            _fixed(f"{side}_eye", "sphere", (0.0125,), _WHITE, eye),
            _fixed(f"{side}_pupil", "sphere", (0.0065,), _DARK, eye + [0, 0.0095, 0]),
            capsule(
                f"{side}_brow",
                eye + [-0.015, 0.004, 0.02],
                eye + [0.015, 0.004, 0.022],
                0.0045,
                pal.hair,
            ),
            _fixed(
                f"{side}_ear",
                "ellipsoid",
                (0.012, 0.02, 0.03),
                pal.skin,
                head + [sx * hx, -0.005, 0.0],
            ),
            capsule(f"{side}_thigh", p[f"{side}_hip"], p[f"{side}_knee"], 0.072, pal.trousers),
            capsule(f"{side}_shank", p[f"{side}_knee"], p[f"{side}_ankle"], 0.055, pal.trousers),
            _fixed(
                f"{side}_shoe",
                "box",
                (0.045, 0.12, 0.04),
                pal.shoes,
                p[f"{side}_ankle"] + [0, 0.05, -0.035],
            ),
        ]
    return parts


def arm_parts(side: str, arm: ArmPoints, pal: Palette, shape: BodyShape) -> list[Part]:
    """Sleeve, upper arm, forearm, palm, fingers and thumb of one arm; person frame.

    The index and pinky fingers start at the ground-truth MCP knuckles (``shape``'s offsets).
    """
    s, e, w = arm.shoulder, arm.elbow, arm.wrist
    k = shape.hand_scale
    f, n = arm.hand_x, arm.hand_y
    palmar = -arm.hand_z if side == "right" else arm.hand_z
    mid = (e + w) / 2.0
    parts = [
        _fixed(f"{side}_deltoid", "sphere", (0.055,), pal.shirt, s),
        capsule(f"{side}_sleeve", s, s + 0.42 * (e - s), 0.05, pal.shirt),
        capsule(f"{side}_upper_arm", s, e, 0.043, pal.skin),
        capsule(f"{side}_forearm_prox", e, mid, 0.038, pal.skin),
        # distal forearm: flattened (radius + ulna side by side): 6.4 cm wide across n, 4.4 cm thick
        capsule(f"{side}_radius", mid + 0.011 * n, w + 0.011 * n, 0.021, pal.skin),
        capsule(f"{side}_ulna", mid - 0.011 * n, w - 0.011 * n, 0.021, pal.skin),
        Part(
            f"{side}_palm",
            "box",
            (0.045 * k, 0.042 * k, 0.014 * k),
            pal.skin,
            w + 0.05 * k * f + 0.004 * palmar,
            np.column_stack((f, n, np.cross(f, n))),
        ),
    ]
    curl = np.radians(30.0)
    (ia, ic), (pa, pc) = shape.index_mcp_offset, shape.pinky_mcp_offset
    fingers = (
        (ia, ic, 0.052, 0.0088),
        (0.092 * k, 0.009 * k, 0.058, 0.0093),
        (0.089 * k, -0.009 * k, 0.054, 0.0088),
        (pa, pc, 0.043, 0.0078),
    )
    for i, (along, across, seg, radius) in enumerate(fingers):
        base = w + along * f + across * n
        knuckle = base + seg * k * f
        tip = knuckle + 0.8 * seg * k * (np.cos(curl) * f + np.sin(curl) * palmar)
        parts += [
            capsule(f"{side}_finger{i}_a", base, knuckle, radius * k, pal.skin),
            capsule(f"{side}_finger{i}_b", knuckle, tip, radius * k * 0.92, pal.skin),
        ]
    t0 = w + k * (0.022 * f + 0.026 * n + 0.008 * palmar)
    t1 = w + k * (0.055 * f + 0.058 * n + 0.018 * palmar)
    t2 = w + k * (0.085 * f + 0.07 * n + 0.022 * palmar)
    parts += [
        capsule(f"{side}_thumb_a", t0, t1, 0.012, pal.skin),
        capsule(f"{side}_thumb_b", t1, t2, 0.0105, pal.skin),
    ]
    return parts


def person_parts(
    shape: BodyShape, right: ArmPoints, left: ArmPoints, pal: Palette, prefix: str = "p0_"
) -> list[Part]:
    """All primitives of a person in the person frame, names prefixed with ``prefix``."""
    parts = (
        trunk_parts(shape, pal)
        + arm_parts("right", right, pal, shape)
        + arm_parts("left", left, pal, shape)
    )
    return [Part(prefix + p.name, p.kind, p.size, p.rgba, p.pos, p.rot) for p in parts]
