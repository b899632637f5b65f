"""A patient's range of motion, and which poses of an arm lie inside it.

The limits are the clinical ones a therapist measures with a goniometer (forward flexion,
extension, abduction, horizontal adduction, internal / external rotation, elbow flexion), turned
into a limit on the elevation that depends on the plane of elevation (:mod:`.arm_model`): the
limit is interpolated linearly in the plane between the anatomical planes where it is measured,

==========================  ==================  ==========================
plane of elevation [deg]    where               elevation limit
==========================  ==================  ==========================
-90                         behind (extension)  ``extension_deg``
0                           frontal plane       ``abduction_deg``
90                          forward             ``forward_flexion_deg``
180 (= -180)                across the body     ``cross_body_deg``
==========================  ==================  ==========================

with horizontal adduction bounding the plane itself for an arm within
:data:`HORIZONTAL_CHECK_BAND_DEG` of the horizontal (lower, the hand reaches further across, to the
opposite hip). Between the planes where a therapist measures, the limit is an interpolation of
those measurements, not a model of the joint's true range cone. The defaults are normal adult ranges (American Academy of Orthopaedic Surgeons, *Joint Motion: Method
of Measuring and Recording*, 1965; the values clinics still use): flexion 180°, extension 60°,
abduction 180°, horizontal adduction 135°, internal rotation 70°, external rotation 90°, elbow
flexion 150°; across the body (plane 180°, the arm over the opposite side) 130°, from the
horizontal adduction. A patient with a reduced range is the same object with smaller numbers.
"""

from __future__ import annotations

from dataclasses import dataclass, fields, replace

import numpy as np
from numpy.typing import NDArray

from rehablfd.errors import ParameterError
from rehablfd.patients.arm_model import ArmAngles

Array = NDArray[np.float64]

#: horizontal adduction is judged while the elevation is within this of 90° [deg]
HORIZONTAL_CHECK_BAND_DEG = 20.0


@dataclass(frozen=True)
class RangeOfMotion:
    """Active range of motion of a patient's arm [deg] (defaults: normal adult, AAOS)."""

    forward_flexion_deg: float = 180.0
    extension_deg: float = 60.0
    abduction_deg: float = 180.0
    cross_body_deg: float = 130.0
    horizontal_adduction_deg: float = 135.0
    internal_rotation_deg: float = 70.0
    external_rotation_deg: float = 90.0
    elbow_flexion_deg: float = 150.0
    #: hyperextension of the elbow allowed [deg] (0: straight is the end of the range)
    elbow_extension_deg: float = 0.0

    def __post_init__(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            top = 90.0 if f.name == "elbow_extension_deg" else 180.0
            if not (isinstance(v, (int, float)) and np.isfinite(v) and 0.0 <= v <= top):
                raise ParameterError(
                    f"range of motion {f.name.removesuffix('_deg')}: expected degrees in "
                    f"[0, {top:g}], got {v!r}"
                )

    def with_limits(self, **limits_deg: float) -> RangeOfMotion:
        """A copy with some limits changed, by clinical name (``forward_flexion=90``)."""
        unknown = sorted(set(limits_deg) - set(LIMIT_NAMES))
        if unknown:
            raise ParameterError(
                f"unknown range-of-motion limit {', '.join(unknown)}; expected one of "
                f"{', '.join(sorted(LIMIT_NAMES))}"
            )
        return replace(self, **{f"{k}_deg": float(v) for k, v in limits_deg.items()})

    def elevation_limit(self, plane_deg: Array) -> Array:
        """The largest elevation [deg] allowed in each plane of elevation [deg] (NaN in, 180 out)."""
        knots = np.array([-180.0, -90.0, 0.0, 90.0, 180.0])
        limits = np.array(
            [
                self.cross_body_deg,
                self.extension_deg,
                self.abduction_deg,
                self.forward_flexion_deg,
                self.cross_body_deg,
            ]
        )
        p = np.asarray(plane_deg, dtype=float)
        return np.where(np.isfinite(p), np.interp(np.nan_to_num(p), knots, limits), 180.0)


#: the clinical names of the limits (``RangeOfMotion.with_limits``, ``--rom NAME=DEG``)
LIMIT_NAMES: tuple[str, ...] = tuple(f.name.removesuffix("_deg") for f in fields(RangeOfMotion))


@dataclass(frozen=True)
class RomViolation:
    """One sample outside the range: which limit, the value and the limit [deg]."""

    index: int
    limit: str
    value_deg: float
    limit_deg: float

    @property
    def excess_deg(self) -> float:
        return abs(self.value_deg) - self.limit_deg


def rom_violations(
    angles: ArmAngles, rom: RangeOfMotion, tolerance_deg: float = 0.0
) -> list[RomViolation]:
    """Every (sample, limit) whose angle lies beyond ``rom`` by more than ``tolerance_deg``, the
    samples in order; undefined angles (NaN) are not judged."""
    out: list[RomViolation] = []
    lim = rom.elevation_limit(angles.plane_of_elevation)
    checks: list[tuple[str, Array, Array]] = [
        ("elevation", angles.elevation, lim),
        (
            "elbow flexion",
            angles.elbow_flexion,
            np.full_like(angles.elevation, rom.elbow_flexion_deg),
        ),
    ]
    near_horizontal = np.abs(angles.elevation - 90.0) <= HORIZONTAL_CHECK_BAND_DEG
    horizontal = np.where(near_horizontal, angles.plane_of_elevation, np.nan)
    checks.append(
        ("horizontal adduction", horizontal, np.full_like(lim, rom.horizontal_adduction_deg))
    )
    psi = angles.axial_rotation
    checks.append(
        (
            "external rotation",
            np.where(psi > 0, psi, np.nan),
            np.full_like(lim, rom.external_rotation_deg),
        )
    )
    checks.append(
        (
            "internal rotation",
            np.where(psi < 0, -psi, np.nan),
            np.full_like(lim, rom.internal_rotation_deg),
        )
    )
    for name, value, limit in checks:
        bad = np.flatnonzero(np.isfinite(value) & (value > limit + tolerance_deg))
        out += [RomViolation(int(i), name, float(value[i]), float(limit[i])) for i in bad]
    return sorted(out, key=lambda v: (v.index, -v.excess_deg))
