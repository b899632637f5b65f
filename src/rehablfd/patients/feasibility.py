"""Whether a scaled exercise path fits a patient's arm, before anything moves.

The path is the wrist's pose in the body frame (origin at the exercising shoulder), the wrist
frame's x axis along the forearm (docs/conventions.md). With the patient's segment lengths the
elbow of every knot follows, ``E = W - L_f x``, and from the shoulder, elbow and wrist the angles
of :mod:`.arm_model`. Three things are checked at every knot:

* **reach**: ``|W| <= L_u + L_f - reach_margin_m + max_overreach_m`` (beyond it the robot would
  pull the arm apart at the shoulder; a straight elbow is a locked toggle that takes no compliance;
  the shoulder girdle's few millimetres of give are the overreach allowed);
* **segments**: ``| |E| - L_u | <= segment_tolerance_m``: the path's position and its forearm
  direction agree with this patient's upper arm (a path scaled from a body of other proportions
  can ask for an elbow in the air);
* **range of motion**: every defined angle inside the patient's :class:`~.rom.RangeOfMotion`.

The first failure, in the order of travel, is the one reported: the share of the path, the limit,
and by how much.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from rehablfd.errors import RehabError
from rehablfd.geometry import quaternion as quat
from rehablfd.patients.arm_model import ArmAngles, arm_angles
from rehablfd.patients.rom import RangeOfMotion, rom_violations

Array = NDArray[np.float64]

_MIRROR = np.array([-1.0, 1.0, 1.0])


class InfeasiblePathError(RehabError):
    """The scaled path asks the patient's arm for a pose it cannot take; the message names where."""


@dataclass(frozen=True)
class PatientArm:
    """The patient's arm as registration measures it [m] and the therapist records it [deg]."""

    upper_arm_m: float
    forearm_m: float
    arm: str = "right"
    rom: RangeOfMotion = field(default_factory=RangeOfMotion)
    #: the wrist stays at least this much inside full reach [m] (a clinical choice; 0: full reach)
    reach_margin_m: float = 0.0
    #: how far beyond full reach a path may ask [m]: the shoulder girdle's give, and the rounding of a
    #: straight-arm path scaled to the patient
    max_overreach_m: float = 0.01
    #: allowed disagreement between the path's elbow and the patient's upper arm [m]: a perceived
    #: forearm axis is a few degrees off (docs/perception.md), which moves the implied elbow by cm
    segment_tolerance_m: float = 0.08
    #: angles may exceed a limit by this much before the path is refused [deg]
    rom_tolerance_deg: float = 5.0

    def __post_init__(self) -> None:
        for name in ("upper_arm_m", "forearm_m"):
            v = getattr(self, name)
            if not (np.isfinite(v) and 0.1 <= v <= 0.6):
                raise RehabError(
                    f"patient {name.removesuffix('_m').replace('_', ' ')}: expected 0.1-0.6 m, got {v!r}"
                )
        if self.arm not in ("right", "left"):
            raise RehabError(f"patient arm must be 'right' or 'left', got {self.arm!r}")
        for name in (
            "reach_margin_m",
            "max_overreach_m",
            "segment_tolerance_m",
            "rom_tolerance_deg",
        ):
            v = getattr(self, name)
            if not (np.isfinite(v) and v >= 0.0):
                raise RehabError(f"{name}: expected a finite value >= 0, got {v!r}")

    @property
    def limb_length_m(self) -> float:
        return self.upper_arm_m + self.forearm_m


@dataclass(frozen=True)
class Feasibility:
    """The checks along the path (knots in the order of travel)."""

    progress: Array  # (n,) share of the path's duration [0..1]
    reach_ratio: Array  # (n,) |W| / (L_u + L_f)
    segment_error_m: Array  # (n,) |E| - L_u [m]
    angles: ArmAngles
    problems: tuple[str, ...]

    @property
    def ok(self) -> bool:
        return not self.problems


def _progress(phases: Array) -> Array:
    s = np.asarray(phases, dtype=float)
    return np.log(s[0] / s) / np.log(s[0] / s[-1])


def assess(phases: Array, positions: Array, quaternions: Array, patient: PatientArm) -> Feasibility:
    """The checks of the module docstring on path knots: ``phases`` (n,) decreasing, ``positions``
    (n, 3) [m] and ``quaternions`` (n, 4) w-x-y-z of the wrist in the body frame."""
    p = np.asarray(positions, dtype=float)
    x = quat.to_matrix(np.asarray(quaternions, dtype=float))[:, :, 0]
    if patient.arm == "left":
        p, x = p * _MIRROR, x * _MIRROR
    elbow = p - patient.forearm_m * x
    r_elbow = np.linalg.norm(elbow, axis=1)
    reach = np.linalg.norm(p, axis=1) / patient.limb_length_m
    seg = r_elbow - patient.upper_arm_m
    ang = arm_angles(elbow, x)
    prog = _progress(phases)
    problems: list[tuple[int, str]] = []
    limit = 1.0 + (patient.max_overreach_m - patient.reach_margin_m) / patient.limb_length_m
    far = np.flatnonzero(reach > limit + 1e-9)
    if far.size:
        i = int(far[0])
        problems.append(
            (
                i,
                (
                    f"the wrist is {100 * reach[i]:.1f} % of the patient's reach "
                    f"({patient.limb_length_m:.3f} m) from the shoulder at {100 * prog[i]:.0f} % of the path, "
                    f"beyond {100 * limit:.1f} % by {100 * (reach[i] - limit) * patient.limb_length_m:.1f} cm"
                ),
            )
        )
    off = np.flatnonzero(np.abs(seg) > patient.segment_tolerance_m)
    if off.size:
        i = int(off[0])
        problems.append(
            (
                i,
                (
                    f"at {100 * prog[i]:.0f} % of the path the wrist's pose puts the elbow "
                    f"{100 * abs(seg[i]):.1f} cm {'beyond' if seg[i] > 0 else 'short of'} the patient's "
                    f"{100 * patient.upper_arm_m:.1f} cm upper arm (tolerance "
                    f"{100 * patient.segment_tolerance_m:.1f} cm)"
                ),
            )
        )
    rom = rom_violations(ang, patient.rom, patient.rom_tolerance_deg)
    if rom:
        v = rom[0]
        where = (
            ""
            if v.limit != "elevation"
            else (f" in the plane of elevation {ang.plane_of_elevation[v.index]:.0f}°")
        )
        problems.append(
            (
                v.index,
                (
                    f"at {100 * prog[v.index]:.0f} % of the path the arm needs {v.value_deg:.1f}° of "
                    f"{v.limit}{where}, beyond the patient's {v.limit_deg:.0f}° by {v.excess_deg:.1f}°"
                ),
            )
        )
    problems.sort(key=lambda t: t[0])
    return Feasibility(
        progress=prog,
        reach_ratio=reach,
        segment_error_m=seg,
        angles=ang,
        problems=tuple(msg for _, msg in problems),
    )


def check_path(
    phases: Array, positions: Array, quaternions: Array, patient: PatientArm
) -> Feasibility:
    """:func:`assess`, raising :class:`InfeasiblePathError` with the first problem on the path."""
    f = assess(phases, positions, quaternions, patient)
    if f.problems:
        more = f" (and {len(f.problems) - 1} more)" if len(f.problems) > 1 else ""
        raise InfeasiblePathError(f"infeasible for this patient: {f.problems[0]}{more}")
    return f


#: the upper arm's share of the shoulder-to-wrist length when registration did not split it:
#: Winter, *Biomechanics and Motor Control of Human Movement* (2009), Table 4.1, upper arm 0.186 H
#: and forearm 0.146 H (the simulated patient's proportions)
UPPER_ARM_FRACTION = 0.186 / (0.186 + 0.146)


def patient_arm(
    limb_length_m: float,
    arm: str = "right",
    rom: RangeOfMotion | None = None,
    upper_arm_m: float | None = None,
) -> PatientArm:
    """A :class:`PatientArm` of ``limb_length_m`` [m], split by :data:`UPPER_ARM_FRACTION` unless
    ``upper_arm_m`` is known."""
    upper = UPPER_ARM_FRACTION * limb_length_m if upper_arm_m is None else float(upper_arm_m)
    return PatientArm(
        upper_arm_m=upper,
        forearm_m=limb_length_m - upper,
        arm=arm,
        rom=rom if rom is not None else RangeOfMotion(),
    )


def check_reference(path: object, patient: PatientArm) -> Feasibility:
    """:func:`check_path` on a :class:`~rehablfd.learning.reference.ReferencePath`'s knots."""
    return check_path(path.phases, path.positions, path.quaternions, patient)  # type: ignore[attr-defined]
