"""The simulated patient's ball shoulder: its rest posture and its passive torques.

MuJoCo's ball joint (``patient/shoulder``) carries the damping (per dof; the scene sets the axial
dof's, the child frame's z being the humerus) and no stiffness: its one isotropic spring,
``−k log(q_rest⁻¹ q)``, couples flexion with the twist once the arm is raised (log of a product:
at 80° of abduction a flexion error also twists the arm), which took the wrist of a passive
abduction 1.9 cm off its path against 0.7 cm on the hinge chain. Added here instead, once per
2 ms control period and held over its physics sub-steps (like a behaviour's torques), as a
generalised force on the ball's three dofs (child frame):

* the **spring**, swing and twist apart: ``−k_swing θ_s a_s`` with ``θ_s`` the angle from the rest
  direction of the upper arm ``u_0`` to ``u`` and ``a_s = unit(u_0 × u)`` (the great circle), and
  ``−k_axial (ψ − ψ_0) u`` on the arm model's axial rotation ``ψ``
  (:func:`rehablfd.sim.joint_angles.shoulder_coordinates`); with these the static forces on the
  handle match the hinge chain's within 0.4 N in the poses where the chain is defined;
* the **range of motion**, a soft stop: beyond the patient's elevation limit in the current plane
  of elevation (:meth:`rehablfd.patients.rom.RangeOfMotion.elevation_limit`, interpolated between
  the planes where a therapist measures it) a torque
  ``τ = −k_lim (θ − θ_max) − d_lim θ̇`` (the damping only while moving outwards) about the
  elevation's axis ``a = unit(u × z)`` (``θ̇ = ω · a``), and beyond the internal / external
  rotation limits the same law on the axial rotation about ``u``.

Why not MuJoCo's own ball limit: it bounds the total angle of the ball's rotation, swing and twist
together, so it can express neither a limit that depends on the plane of elevation (180° overhead
in flexion, 60° in extension) nor separate rotation limits; a stiff constraint also makes the
patient a wall, where a soft stop is what a therapist feels at the end of a passive range.
The spring's swing is singular only with the arm pointing opposite its rest direction (170° of
elevation across the body, outside every range), the twist straight overhead (there it is off).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from functools import lru_cache

import numpy as np

from rehablfd.patients.arm_model import humerus_rotation
from rehablfd.patients.rom import RangeOfMotion
from rehablfd.sim import joint_angles as ja

#: stiffness of the range-of-motion stop [N m/rad]: a 50 N push on a 0.6 m arm (30 N m) goes
#: 0.1 rad (6°) past the limit
ROM_LIMIT_STIFFNESS = 300.0
#: its damping while moving outwards [N m s/rad]
ROM_LIMIT_DAMPING = 3.0
_KNOT_PLANES = (-180.0, -90.0, 0.0, 90.0, 180.0)


def rest_quaternion(
    abduction_deg: float, flexion_deg: float, rotation_deg: float, side: float
) -> np.ndarray:
    """The ball's quaternion (w-x-y-z) at the shoulder coordinates' rest angles [deg]: the
    direction with that frontal abduction and ``asin(u_y)`` flexion, twisted by the rotation
    about the arm (mirrored for the left arm, ``side`` −1)."""
    a, f = math.radians(abduction_deg), math.radians(flexion_deg)
    uy = math.sin(f)
    horiz = math.cos(f)
    u = np.array([horiz * math.sin(a), uy, -horiz * math.cos(a)])
    elevation = math.degrees(math.acos(max(-1.0, min(1.0, -u[2]))))
    plane = math.degrees(math.atan2(u[1], u[0]))
    r = humerus_rotation(plane, elevation, rotation_deg)
    return matrix_quaternion(r, side)


def matrix_quaternion(r_right: np.ndarray, side: float) -> np.ndarray:
    """The ball's quaternion of a right-arm humerus rotation (3, 3), mirrored (``M R M``,
    ``M = diag(−1, 1, 1)``) for the left arm; w >= 0."""
    m = np.diag([side, 1.0, 1.0])
    r = m @ np.asarray(r_right, dtype=float) @ m
    w = math.sqrt(max(0.0, 1.0 + r[0, 0] + r[1, 1] + r[2, 2])) / 2.0
    if w > 1e-6:
        q = np.array(
            [
                w,
                (r[2, 1] - r[1, 2]) / (4 * w),
                (r[0, 2] - r[2, 0]) / (4 * w),
                (r[1, 0] - r[0, 1]) / (4 * w),
            ]
        )
    else:  # a half turn: the axis from the diagonal
        axis = np.sqrt(np.clip((np.diag(r) + 1.0) / 2.0, 0.0, 1.0))
        i = int(np.argmax(axis))
        for j in range(3):
            if j != i:
                axis[j] = math.copysign(axis[j], r[i, j] + r[j, i])
        q = np.array([0.0, *axis])
    return q / np.linalg.norm(q)


def elevation_limit_deg(rom: RangeOfMotion, plane_deg: float) -> float:
    """:meth:`RangeOfMotion.elevation_limit` of one plane [deg] (plain floats)."""
    limits = (
        rom.cross_body_deg,
        rom.extension_deg,
        rom.abduction_deg,
        rom.forward_flexion_deg,
        rom.cross_body_deg,
    )
    p = max(-180.0, min(180.0, plane_deg))
    for i in range(4):
        if p <= _KNOT_PLANES[i + 1]:
            w = (p - _KNOT_PLANES[i]) / 90.0
            return limits[i] + w * (limits[i + 1] - limits[i])
    return limits[-1]


def _axial_rotation(
    u: tuple[float, float, float], yh: tuple[float, float, float], side: float
) -> float:
    """The arm model's axial rotation [rad] of the humerus with direction ``u`` and forward axis
    ``yh`` (trunk axes, not mirrored), :func:`rehablfd.sim.joint_angles.shoulder_coordinates`'s
    written out: the swing reference ``r`` of the side-normalised ``u`` is unit and normal to it,
    so ``ψ = atan2(yh · (u × r), yh · r)``; NaN straight up."""
    ux, uy, uz = side * u[0], u[1], u[2]
    hx, hy, hz = side * yh[0], yh[1], yh[2]
    c = -uz
    if 1.0 + c < 1e-9:
        return math.nan
    k = -ux / (1.0 + c)
    rx, ry, rz = uy * k, c - ux * k, uy
    cx, cy, cz = uy * rz - uz * ry, uz * rx - ux * rz, ux * ry - uy * rx
    return math.atan2(hx * cx + hy * cy + hz * cz, hx * rx + hy * ry + hz * rz)


@lru_cache(maxsize=64)
def _rest_axes(q_rest: tuple[float, ...], side: float) -> tuple[tuple[float, float, float], float]:
    """The rest direction of the upper arm (trunk axes) and its axial rotation [rad]."""
    rr = ja.quat_rows(q_rest)
    u0 = (-rr[0][2], -rr[1][2], -rr[2][2])
    return u0, _axial_rotation(u0, (rr[0][1], rr[1][1], rr[2][1]), side)


@lru_cache(maxsize=64)
def _lowest_limit_rad(rom: RangeOfMotion) -> float:
    """The smallest elevation limit over all planes [rad] (below it no plane needs looking at)."""
    return math.radians(
        min(rom.cross_body_deg, rom.extension_deg, rom.abduction_deg, rom.forward_flexion_deg)
    )


def _stop(excess: float, rate: float) -> float:
    """The soft stop's torque [N m] for an angle ``excess`` [rad] > 0 past a limit and its rate
    [rad/s] (positive outwards)."""
    return -ROM_LIMIT_STIFFNESS * excess - (ROM_LIMIT_DAMPING * rate if rate > 0.0 else 0.0)


def passive_torque(
    q: Sequence[float],
    omega: Sequence[float],
    q_rest: Sequence[float],
    side: float,
    rom: RangeOfMotion,
    k_swing: float,
    k_axial: float,
) -> tuple[float, float, float]:
    """The torque (3,) [N m] in the ball's child frame added to MuJoCo's (module docstring), at the
    ball's quaternion ``q`` and angular velocity ``omega`` (child frame, MuJoCo's ``qvel``)."""
    r = ja.quat_rows(q)
    # u and the humerus's forward axis in trunk axes (not mirrored: the elevation and the twist
    # about u are the same for both arms; the plane is read side-normalised)
    u = (-r[0][2], -r[1][2], -r[2][2])
    # the angular velocity in trunk axes: R ω
    wx = r[0][0] * omega[0] + r[0][1] * omega[1] + r[0][2] * omega[2]
    wy = r[1][0] * omega[0] + r[1][1] * omega[1] + r[1][2] * omega[2]
    wz = r[2][0] * omega[0] + r[2][1] * omega[1] + r[2][2] * omega[2]
    psi = _axial_rotation(u, (r[0][1], r[1][1], r[2][1]), side)
    # the spring: the swing back to the rest direction along the great circle, the twist about u
    u0, psi0 = _rest_axes(tuple(q_rest), side)
    ax = (u0[1] * u[2] - u0[2] * u[1], u0[2] * u[0] - u0[0] * u[2], u0[0] * u[1] - u0[1] * u[0])
    sin_sw = math.sqrt(ax[0] * ax[0] + ax[1] * ax[1] + ax[2] * ax[2])
    world = [0.0, 0.0, 0.0]
    if sin_sw > 1e-12:
        k = -k_swing * math.atan2(sin_sw, u0[0] * u[0] + u0[1] * u[1] + u0[2] * u[2]) / sin_sw
        world = [k * ax[0], k * ax[1], k * ax[2]]
    if math.isfinite(psi):
        t = -k_axial * math.remainder(psi - psi0, math.tau) * side
        world = [world[0] + t * u[0], world[1] + t * u[1], world[2] + t * u[2]]
    elevation = math.acos(max(-1.0, min(1.0, -u[2])))
    excess = -1.0
    if elevation > _lowest_limit_rad(rom):
        excess = elevation - math.radians(
            elevation_limit_deg(rom, math.degrees(math.atan2(u[1], side * u[0])))
        )
    sin_e = math.hypot(u[0], u[1])
    if excess > 0.0 and sin_e > 1e-9:
        a = (u[1] / sin_e, -u[0] / sin_e, 0.0)  # unit(u × z): the elevation's axis
        tau = _stop(excess, wx * a[0] + wy * a[1])
        world = [world[0] + tau * a[0], world[1] + tau * a[1], world[2]]
    if math.isfinite(psi):
        spin = (
            wx * u[0] + wy * u[1] + wz * u[2]
        ) * side  # + external, as psi (mirrored for the left arm)
        over = psi - math.radians(rom.external_rotation_deg)
        under = -math.radians(rom.internal_rotation_deg) - psi
        tau = _stop(over, spin) if over > 0.0 else (-_stop(under, -spin) if under > 0.0 else 0.0)
        if tau:
            world = [
                world[0] + side * tau * u[0],
                world[1] + side * tau * u[1],
                world[2] + side * tau * u[2],
            ]
    # to the child frame: Rᵀ t
    return (
        r[0][0] * world[0] + r[1][0] * world[1] + r[2][0] * world[2],
        r[0][1] * world[0] + r[1][1] * world[1] + r[2][1] * world[2],
        r[0][2] * world[0] + r[1][2] * world[1] + r[2][2] * world[2],
    )
