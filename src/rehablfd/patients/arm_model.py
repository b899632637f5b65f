"""The arm's joint angles without a singularity where people exercise.

The humerus relative to the thorax follows the ISB recommendation (Wu et al., J Biomech 38, 2005,
§2.4.2: plane of elevation, elevation, axial rotation), written for this project's body frame
(docs/conventions.md: x to the side of the exercising arm once side-normalised, y forward, z up).
With ``S, E, W`` the shoulder, elbow and wrist centres, ``u = unit(E - S)`` and
``f = unit(W - E)``::

    elevation          theta = acos(-u_z)                  0 hanging, 90 horizontal, 180 overhead
    plane of elevation phi   = atan2(u_y, u_x)             0 abduction (frontal plane), +90 forward
                                                           flexion, 180 across the body, -90 behind
    axial rotation     psi   = atan2(f_n . (u x r), f_n . r)   + external
                       r = swing(y): the body's forward axis carried by the shortest rotation that
                       takes the hanging direction (0, 0, -1) to u;  f_n = f made normal to u
    elbow flexion            = acos(u . f)                 0 straight

``theta`` and ``phi`` are a polar chart of the upper arm's direction whose only singular points
are straight down (``phi`` undefined, and meaningless: every plane is the same there) and
straight up; the swing reference ``r`` of the axial rotation is continuous everywhere but
straight overhead (``theta = 180°``), where the shortest swing is not unique. Forward flexion
past 90°, horizontal ab/adduction and the diagonals are all regular, unlike the Euler chain
``R_y(-abduction) R_x(flexion) R_z(-rotation)`` of docs/conventions.md, which locks at 90° of
flexion. With the arm hanging, ``psi`` equals that chain's ``shoulder_rotation``.

Undefined (NaN): ``phi`` for ``theta <`` :data:`MIN_ELEVATION_FOR_PLANE_DEG`; ``psi`` for an elbow
flexed less than :data:`MIN_FLEXION_FOR_ROTATION_DEG` (no forearm to measure it by) or
``theta >`` :data:`MAX_ELEVATION_FOR_ROTATION_DEG`.

The clinical angles are read from the same direction, each where it is defined:
forward flexion ``atan2(u_y, -u_z)`` (sagittal projection) and abduction ``atan2(u_x, -u_z)``
(frontal projection), each NaN when the arm points within :data:`MIN_PROJECTION_DEG` of the
other plane's normal (flexion is undefined for an arm pointing straight sideways, abduction for
one pointing straight forward); horizontal adduction ``phi - 0`` measured from the frontal plane
while the arm is within 45° of horizontal (+ across the body), NaN otherwise.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]

MIN_ELEVATION_FOR_PLANE_DEG = 10.0
MIN_FLEXION_FOR_ROTATION_DEG = 20.0
MAX_ELEVATION_FOR_ROTATION_DEG = 170.0
#: a projected angle needs the arm this far [deg] out of the plane's normal
MIN_PROJECTION_DEG = 15.0
#: horizontal ab/adduction is reported while the elevation is within this of 90° [deg]
HORIZONTAL_BAND_DEG = 45.0

_HANG = np.array([0.0, 0.0, -1.0])
_FORWARD = np.array([0.0, 1.0, 0.0])


@dataclass(frozen=True)
class ArmAngles:
    """Per-sample angles [deg], each (n,); NaN where undefined (module docstring)."""

    plane_of_elevation: Array
    elevation: Array
    axial_rotation: Array
    elbow_flexion: Array
    forward_flexion: Array
    abduction: Array
    horizontal_adduction: Array

    def as_dict(self) -> dict[str, Array]:
        return {name: getattr(self, name) for name in ANGLE_NAMES}


ANGLE_NAMES: tuple[str, ...] = (
    "plane_of_elevation",
    "elevation",
    "axial_rotation",
    "elbow_flexion",
    "forward_flexion",
    "abduction",
    "horizontal_adduction",
)
#: the angles reported beside the Euler chain's (perception, the synthetic ground truth): the elbow
#: flexion and the frontal abduction are the same numbers as the chain's, under its names
CHART_ANGLES: tuple[str, ...] = (
    "plane_of_elevation",
    "elevation",
    "axial_rotation",
    "forward_flexion",
    "horizontal_adduction",
)


def _unit(v: Array) -> Array:
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    return v / np.where(n > 1e-12, n, np.nan)


def swing_reference(u: Array) -> Array:
    """The forward axis ``y`` carried by the shortest rotation from hanging to ``u`` (n, 3) (unit).

    Rodrigues for the rotation taking ``h = (0, 0, -1)`` to ``u``: with ``c = h . u`` and
    ``k = h x u``, ``R v = v c + (k x v) + k (k . v) / (1 + c)``. NaN where ``u`` points straight up.
    """
    u = np.asarray(u, dtype=float)
    c = u @ _HANG
    k = np.cross(_HANG, u)
    v = np.broadcast_to(_FORWARD, u.shape)
    den = 1.0 + c
    safe = den > 1e-9
    r = (
        v * c[:, None]
        + np.cross(k, v)
        + k * (np.sum(k * v, axis=1) / np.where(safe, den, 1.0))[:, None]
    )
    r[~safe] = np.nan
    return r


def arm_angles(upper_arm_dirs: Array, forearm_dirs: Array) -> ArmAngles:
    """The angles of unit upper-arm directions ``u`` and forearm directions ``f`` (n, 3), body frame,
    side-normalised (a left arm mirrored x -> -x by the caller)."""
    u = _unit(np.atleast_2d(np.asarray(upper_arm_dirs, dtype=float)))
    f = _unit(np.atleast_2d(np.asarray(forearm_dirs, dtype=float)))
    if u.shape != f.shape or u.shape[-1] != 3:
        raise ValueError(
            f"expected two (n, 3) arrays of the same shape, got {u.shape} and {f.shape}"
        )
    elevation = np.degrees(np.arccos(np.clip(-u[:, 2], -1.0, 1.0)))
    plane = np.degrees(np.arctan2(u[:, 1], u[:, 0]))
    plane = np.where(elevation >= MIN_ELEVATION_FOR_PLANE_DEG, plane, np.nan)
    elbow = np.degrees(np.arccos(np.clip(np.sum(u * f, axis=1), -1.0, 1.0)))
    r = swing_reference(u)
    fn = _unit(f - np.sum(f * u, axis=1, keepdims=True) * u)
    psi = np.degrees(np.arctan2(np.sum(fn * np.cross(u, r), axis=1), np.sum(fn * r, axis=1)))
    psi = np.where(
        (elbow >= MIN_FLEXION_FOR_ROTATION_DEG) & (elevation <= MAX_ELEVATION_FOR_ROTATION_DEG),
        psi,
        np.nan,
    )
    lim = np.sin(np.radians(MIN_PROJECTION_DEG))
    flexion = np.where(
        np.hypot(u[:, 1], u[:, 2]) >= lim, np.degrees(np.arctan2(u[:, 1], -u[:, 2])), np.nan
    )
    abduction = np.where(
        np.hypot(u[:, 0], u[:, 2]) >= lim, np.degrees(np.arctan2(u[:, 0], -u[:, 2])), np.nan
    )
    horizontal = np.where(np.abs(elevation - 90.0) <= HORIZONTAL_BAND_DEG, plane, np.nan)
    return ArmAngles(
        plane_of_elevation=plane,
        elevation=elevation,
        axial_rotation=psi,
        elbow_flexion=elbow,
        forward_flexion=flexion,
        abduction=abduction,
        horizontal_adduction=horizontal,
    )


def arm_angles_from_joints(
    shoulder: Array, elbow: Array, wrist: Array, arm: str = "right"
) -> ArmAngles:
    """:func:`arm_angles` of joint centres (n, 3) [m] in the body frame; ``arm`` 'right' or 'left'
    (a left arm is mirrored x -> -x so both read alike)."""
    mirror = np.array([-1.0, 1.0, 1.0]) if arm == "left" else np.ones(3)
    if arm not in ("right", "left"):
        raise ValueError(f"arm must be 'right' or 'left', got {arm!r}")
    s, e, w = (np.atleast_2d(np.asarray(p, dtype=float)) * mirror for p in (shoulder, elbow, wrist))
    return arm_angles(e - s, w - e)


def upper_arm_direction(plane_deg: float, elevation_deg: float) -> Array:
    """The unit upper-arm direction (3,) of a plane of elevation and an elevation [deg] (the inverse
    of the chart: ``u = (sin t cos p, sin t sin p, -cos t)``)."""
    p, t = np.radians(plane_deg), np.radians(elevation_deg)
    return np.array([np.sin(t) * np.cos(p), np.sin(t) * np.sin(p), -np.cos(t)])


def humerus_rotation(plane_deg: float, elevation_deg: float, axial_rotation_deg: float) -> Array:
    """The humerus's rotation (3, 3) from the hanging arm: the swing to the direction of
    :func:`upper_arm_direction`, then the twist by the axial rotation about the arm's own axis
    (``R = R_twist(psi, u) R_swing``), so that :func:`arm_angles` reads the three angles back.

    In the frontal plane without rotation it equals the Euler chain's ``R_y(-abduction)``, and
    with the arm there and rotated, ``R_y(-abduction) R_z(-rotation)``: the chain and the chart
    agree wherever the chain is defined without flexion.
    """
    u = upper_arm_direction(plane_deg, elevation_deg)
    c = float(u @ _HANG)
    k = np.cross(_HANG, u)
    kx = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    if 1.0 + c < 1e-12:  # straight up: any half turn about a horizontal axis; take the frontal one
        swing = np.diag([-1.0, 1.0, -1.0])
    else:
        swing = np.eye(3) + kx + (kx @ kx) / (1.0 + c)
    psi = np.radians(axial_rotation_deg)
    ux = np.array([[0.0, -u[2], u[1]], [u[2], 0.0, -u[0]], [-u[1], u[0], 0.0]])
    twist = np.eye(3) + np.sin(psi) * ux + (1.0 - np.cos(psi)) * (ux @ ux)
    return twist @ swing


def arm_axes(
    r_humerus: Array, elbow_flexion_rad: float, pronation_rad: float
) -> tuple[Array, Array, Array]:
    """The upper arm ``u``, forearm ``f`` and thumb-side ``n`` unit directions (3,) of an arm whose
    humerus has turned by ``r_humerus`` (3, 3) from hanging.

    In the hanging humerus's frame the forearm flexes forward, ``f = (0, sin e, -cos e)``, and the
    thumb side of a neutral forearm is ``n0 = (0, cos e, sin e)``; pronation turns it about ``-f``
    (Rodrigues). Both the rendered therapist and the library's wrist paths are built from these.
    """
    e = elbow_flexion_rad
    u = r_humerus @ np.array([0.0, 0.0, -1.0])
    f = r_humerus @ np.array([0.0, np.sin(e), -np.cos(e)])
    n0 = r_humerus @ np.array([0.0, np.cos(e), np.sin(e)])
    k = -f
    n = (
        n0 * np.cos(pronation_rad)
        + np.cross(k, n0) * np.sin(pronation_rad)
        + k * (k @ n0) * (1.0 - np.cos(pronation_rad))
    )
    return u, f, n
