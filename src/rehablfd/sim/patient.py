"""The simulated patient: a seated human upper limb described by a few anthropometric numbers.

Segment lengths, masses, centres of mass and radii of gyration come from the standard
anthropometric proportions of Winter, *Biomechanics and Motor Control of Human Movement*, 4th ed.
(2009), Table 4.1 (after Dempster), as fractions of body height ``H`` and body mass ``M``:

==============  ==========  ==========  ===================  ===================
segment         length/H    mass/M      COM / length (prox)  r_gyr / length (COM)
==============  ==========  ==========  ===================  ===================
upper arm       0.186       0.028       0.436                0.322
forearm         0.146       0.016       0.430                0.303
hand            0.108       0.006       0.506                0.297
==============  ==========  ==========  ===================  ===================

plus biacromial (shoulder) width ``0.259 H`` and hip-joint-to-shoulder height
``(0.818 − 0.530) H = 0.288 H``. The only length the caller gives is ``limb_length`` (shoulder to
wrist, the paper's ``L``), so ``H = L / (0.186 + 0.146)`` and the upper arm is 56 % of ``L``.

Joints, from the trunk outwards (docs/simulation.md; 0 at anatomical neutral: arm hanging, elbow
straight, thumb forward): a compliant 3-DoF translational shoulder girdle, then the glenohumeral
joint as one MuJoCo **ball** joint ``shoulder`` (no gimbal lock anywhere: its angles are read in the
arm model of :mod:`rehablfd.patients.arm_model` from its quaternion, :mod:`rehablfd.sim.joint_angles`),
then hinges ``elbow_flexion`` → ``forearm_pronation`` (about the forearm) → ``wrist_flexion`` →
``wrist_deviation`` (radial positive).

The shoulder's three :class:`JointSpec` entries (``shoulder_abduction``, ``shoulder_flexion``,
``shoulder_rotation``) name *coordinates* of the ball (the angles a strap or a behaviour acts on)
and carry its passive properties: the swing stiffness and damping (abduction's and flexion's, one
number for the ball) and the axial ones (rotation's). The shoulder's range of motion is the
patient's :class:`~rehablfd.patients.rom.RangeOfMotion` (``PatientSpec.rom``), enforced by a soft
limit on the elevation that depends on the plane of elevation (:mod:`rehablfd.sim.shoulder`); the
coordinates' ``rom_deg`` only bound the angles a strap may be set at.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Literal

import numpy as np

from rehablfd.errors import ParameterError
from rehablfd.patients.rom import RangeOfMotion

# Winter (2009) Table 4.1 ------------------------------------------------------------------------
UPPER_ARM_LENGTH_PER_H = 0.186
FOREARM_LENGTH_PER_H = 0.146
HAND_LENGTH_PER_H = 0.108
UPPER_ARM_MASS_PER_M = 0.028
FOREARM_MASS_PER_M = 0.016
HAND_MASS_PER_M = 0.006
UPPER_ARM_COM_PER_LENGTH = 0.436
FOREARM_COM_PER_LENGTH = 0.430
HAND_COM_PER_LENGTH = 0.506
UPPER_ARM_GYRATION_PER_LENGTH = 0.322
FOREARM_GYRATION_PER_LENGTH = 0.303
HAND_GYRATION_PER_LENGTH = 0.297
SHOULDER_WIDTH_PER_H = 0.259
HIP_TO_SHOULDER_PER_H = 0.818 - 0.530

#: the patient's joint coordinates (trunk outwards): the ball shoulder's three (:data:`SHOULDER_COORDINATES`),
#: then the hinges (:data:`HINGE_NAMES`); the names straps, behaviours and :class:`JointSpec` use
JOINT_NAMES: tuple[str, ...] = (
    "shoulder_abduction",
    "shoulder_flexion",
    "shoulder_rotation",
    "elbow_flexion",
    "forearm_pronation",
    "wrist_flexion",
    "wrist_deviation",
)

#: coordinates of the ball shoulder (values and torques through :mod:`rehablfd.sim.joint_angles`)
SHOULDER_COORDINATES: tuple[str, ...] = JOINT_NAMES[:3]
#: the MuJoCo hinges after the ball, in kinematic order
HINGE_NAMES: tuple[str, ...] = JOINT_NAMES[3:]
#: the arm model's shoulder angles a behaviour or a strap may also use (ISB, :mod:`rehablfd.patients.arm_model`)
ARM_MODEL_COORDINATES: tuple[str, ...] = ("plane_of_elevation", "elevation", "axial_rotation")
#: every name :class:`rehablfd.sim.behaviours.BehaviourContext` answers and ``joint_torques`` accepts
COORDINATE_NAMES: tuple[str, ...] = JOINT_NAMES + ARM_MODEL_COORDINATES
#: the MuJoCo ball joint of the shoulder (``patient/shoulder``)
SHOULDER_JOINT = "shoulder"

#: translational joints of the shoulder girdle (trunk axes), before the shoulder hinges
GIRDLE_JOINTS: tuple[str, ...] = ("girdle_x", "girdle_y", "girdle_z")

#: the joint angles reported by :meth:`rehablfd.sim.world.SimWorld.patient_joint_angles`: the
#: perception module's five, then the arm model's chart angles (as perception reports them)
REPORTED_JOINTS: tuple[str, ...] = (
    "elbow_flexion",
    "shoulder_abduction",
    "shoulder_flexion",
    "shoulder_rotation",
    "forearm_pronation",
    "plane_of_elevation",
    "elevation",
    "axial_rotation",
    "forward_flexion",
    "horizontal_adduction",
)


@dataclass(frozen=True)
class JointSpec:
    """Passive properties of one patient joint.

    Attributes
    ----------
    name : str
        One of :data:`JOINT_NAMES`.
    stiffness : float
        Passive stiffness about ``rest_deg`` [N m/rad].
    damping : float
        Viscous damping [N m s/rad].
    rom_deg : tuple[float, float]
        Range of motion (lower, upper) [deg]: a stiff limit of a hinge (narrowed further by the
        patient's :class:`~rehablfd.patients.rom.RangeOfMotion` for the elbow); for a shoulder
        coordinate only the angles a strap may hold it at.
    rest_deg : float
        Angle where the passive spring is relaxed [deg].
    """

    name: str
    stiffness: float
    damping: float
    rom_deg: tuple[float, float]
    rest_deg: float = 0.0

    def __post_init__(self) -> None:
        if self.name not in JOINT_NAMES:
            raise ParameterError(
                f"JointSpec.name: unknown joint {self.name!r}, expected one of {JOINT_NAMES}"
            )
        if not (math.isfinite(self.stiffness) and self.stiffness >= 0.0):
            raise ParameterError(
                f"JointSpec({self.name}).stiffness: must be finite and >= 0, got {self.stiffness}"
            )
        if not (math.isfinite(self.damping) and self.damping >= 0.0):
            raise ParameterError(
                f"JointSpec({self.name}).damping: must be finite and >= 0, got {self.damping}"
            )
        lo, hi = self.rom_deg
        if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
            raise ParameterError(
                f"JointSpec({self.name}).rom_deg: need finite lower < upper, got {self.rom_deg}"
            )
        if not lo <= self.rest_deg <= hi:
            raise ParameterError(
                f"JointSpec({self.name}).rest_deg: {self.rest_deg} outside rom_deg {self.rom_deg}"
            )


#: Relaxed adult defaults. Stiffness and damping are of the order measured for relaxed passive
#: joints (elbow ≈ 2 N m/rad, shoulder ≈ 5 N m/rad; e.g. Wiegner & Watts 1986); ranges of motion
#: are the AAOS normal values, slightly narrowed. The shoulder's rest posture is 10° of abduction.
DEFAULT_JOINTS: tuple[JointSpec, ...] = (
    JointSpec("shoulder_abduction", 5.0, 0.8, (-30.0, 170.0), 10.0),
    JointSpec("shoulder_flexion", 5.0, 0.8, (-50.0, 170.0), 0.0),
    JointSpec("shoulder_rotation", 3.0, 0.4, (-70.0, 90.0), 0.0),
    JointSpec("elbow_flexion", 3.0, 0.3, (-5.0, 145.0), 10.0),
    JointSpec("forearm_pronation", 1.0, 0.1, (-85.0, 80.0), 0.0),
    JointSpec("wrist_flexion", 1.0, 0.05, (-70.0, 80.0), 0.0),
    JointSpec("wrist_deviation", 1.0, 0.05, (-30.0, 20.0), 0.0),
)


@dataclass(frozen=True)
class Segment:
    """Derived inertial and geometric data of one limb segment (SI units)."""

    length: float  # [m]
    mass: float  # [kg]
    com: float  # distance of the COM from the proximal joint [m]
    inertia_transverse: float  # about the COM, perpendicular to the long axis [kg m²]
    inertia_axial: float  # about the long axis [kg m²]
    radius: float  # visual radius [m]


def _segment(
    length: float, mass: float, com_ratio: float, gyr_ratio: float, radius: float
) -> Segment:
    k = gyr_ratio * length
    return Segment(
        length=length,
        mass=mass,
        com=com_ratio * length,
        inertia_transverse=mass * k * k,
        inertia_axial=0.5 * mass * radius * radius,
        radius=radius,
    )


@dataclass(frozen=True)
class PatientSpec:
    """A seated patient: anthropometrics, posture of the trunk, passive joint properties.

    Attributes
    ----------
    limb_length : float
        Shoulder-to-wrist length ``L`` [m] (upper arm + forearm), 0.35–0.85.
    arm : {'right', 'left'}
        The exercising arm; the body frame's origin is at its shoulder.
    body_mass : float
        [kg], 30–200; segment masses are fractions of it.
    trunk_position : tuple[float, float, float]
        Midpoint between the hip joints in the world frame [m] (the trunk rotates about it).
    trunk_yaw_deg : float
        Rotation of the trunk about the world vertical [deg], 0 facing world +y, positive
        counter-clockwise seen from above; within ±90.
    trunk_lean_deg : float
        Forward lean of the trunk [deg] (positive = shoulders move forward), −30…45.
    trunk_side_lean_deg : float
        Sideways lean [deg] (positive = shoulders move to the patient's right), ±30.
    joints : tuple[JointSpec, ...]
        One :class:`JointSpec` per name in :data:`JOINT_NAMES` (any order); the shoulder's
        abduction and flexion entries must have the same stiffness (the ball's swing spring).
    rom : RangeOfMotion
        The patient's range of motion (default normal adult, AAOS): the simulated shoulder's soft
        limit on the elevation in each plane of elevation and on the axial rotation, and the
        elbow's flexion / extension stop. A reduced range is the rehabilitation case.
    girdle_stiffness : float
        Translational stiffness of the shoulder girdle [N/m]: the humeral head can move a few
        centimetres (scapula and clavicle) instead of being fixed to the trunk. Without it a
        straight arm is a toggle: a millimetre of path error along the arm becomes tens of
        newtons.
    girdle_damping : float
        [N s/m].
    girdle_range : float
        Maximum girdle displacement along each trunk axis [m].
    seed : int
        Seed of this patient's random behaviour (tremor phase, ...) unless a behaviour sets its own.
    """

    limb_length: float = 0.58
    arm: Literal["right", "left"] = "right"
    body_mass: float = 75.0
    trunk_position: tuple[float, float, float] = (0.0, 0.0, 0.55)
    trunk_yaw_deg: float = 0.0
    trunk_lean_deg: float = 0.0
    trunk_side_lean_deg: float = 0.0
    joints: tuple[JointSpec, ...] = DEFAULT_JOINTS
    girdle_stiffness: float = 3000.0
    girdle_damping: float = 40.0
    girdle_range: float = 0.04
    seed: int = 0
    rom: RangeOfMotion = field(default_factory=RangeOfMotion)
    _joint_map: dict[str, JointSpec] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        def need(ok: bool, name: str, msg: str) -> None:
            if not ok:
                raise ParameterError(f"PatientSpec.{name}: {msg}")

        need(
            math.isfinite(self.limb_length) and 0.35 <= self.limb_length <= 0.85,
            "limb_length",
            f"expected 0.35..0.85 m, got {self.limb_length}",
        )
        need(self.arm in ("right", "left"), "arm", f"expected 'right' or 'left', got {self.arm!r}")
        need(
            math.isfinite(self.body_mass) and 30.0 <= self.body_mass <= 200.0,
            "body_mass",
            f"expected 30..200 kg, got {self.body_mass}",
        )
        pos = np.asarray(self.trunk_position, dtype=float)
        need(
            pos.shape == (3,) and bool(np.all(np.isfinite(pos))),
            "trunk_position",
            f"expected 3 finite numbers, got {self.trunk_position}",
        )
        object.__setattr__(self, "trunk_position", tuple(float(v) for v in pos))
        need(
            math.isfinite(self.trunk_yaw_deg) and abs(self.trunk_yaw_deg) <= 90.0,
            "trunk_yaw_deg",
            f"expected within ±90 deg, got {self.trunk_yaw_deg}",
        )
        need(
            math.isfinite(self.trunk_lean_deg) and -30.0 <= self.trunk_lean_deg <= 45.0,
            "trunk_lean_deg",
            f"expected -30..45 deg, got {self.trunk_lean_deg}",
        )
        need(
            math.isfinite(self.trunk_side_lean_deg) and abs(self.trunk_side_lean_deg) <= 30.0,
            "trunk_side_lean_deg",
            f"expected within ±30 deg, got {self.trunk_side_lean_deg}",
        )
        need(
            math.isfinite(self.girdle_stiffness) and 200.0 <= self.girdle_stiffness <= 1e5,
            "girdle_stiffness",
            f"expected 200..1e5 N/m, got {self.girdle_stiffness}",
        )
        need(
            math.isfinite(self.girdle_damping) and self.girdle_damping >= 0.0,
            "girdle_damping",
            f"must be >= 0 N s/m, got {self.girdle_damping}",
        )
        need(
            math.isfinite(self.girdle_range) and 0.0 < self.girdle_range <= 0.1,
            "girdle_range",
            f"expected (0, 0.1] m, got {self.girdle_range}",
        )
        names = [j.name for j in self.joints]
        need(
            sorted(names) == sorted(JOINT_NAMES),
            "joints",
            f"need exactly one JointSpec per joint {JOINT_NAMES}, got {names}",
        )
        object.__setattr__(self, "_joint_map", {j.name: j for j in self.joints})
        abd, flex = self._joint_map["shoulder_abduction"], self._joint_map["shoulder_flexion"]
        need(
            abd.stiffness == flex.stiffness,
            "joints",
            f"the ball shoulder has one swing stiffness: shoulder_abduction's ({abd.stiffness}) and "
            f"shoulder_flexion's ({flex.stiffness}) must be equal",
        )
        need(
            isinstance(self.rom, RangeOfMotion),
            "rom",
            f"expected a RangeOfMotion, got {self.rom!r}",
        )
        elbow = self._joint_map["elbow_flexion"]
        need(
            -self.rom.elbow_extension_deg <= elbow.rest_deg <= self.rom.elbow_flexion_deg,
            "rom",
            f"the elbow's rest angle {elbow.rest_deg} deg lies outside the elbow range "
            f"{-self.rom.elbow_extension_deg:g}..{self.rom.elbow_flexion_deg:g} deg",
        )

    # --- derived quantities ------------------------------------------------------------------
    @property
    def height(self) -> float:
        """Body height implied by the limb length [m]."""
        return self.limb_length / (UPPER_ARM_LENGTH_PER_H + FOREARM_LENGTH_PER_H)

    @property
    def side(self) -> float:
        """+1 for the right arm, −1 for the left (the sign of the exercising shoulder's x)."""
        return 1.0 if self.arm == "right" else -1.0

    @property
    def upper_arm(self) -> Segment:
        h = self.height
        return _segment(
            UPPER_ARM_LENGTH_PER_H * h,
            UPPER_ARM_MASS_PER_M * self.body_mass,
            UPPER_ARM_COM_PER_LENGTH,
            UPPER_ARM_GYRATION_PER_LENGTH,
            0.045,
        )

    @property
    def forearm(self) -> Segment:
        h = self.height
        return _segment(
            FOREARM_LENGTH_PER_H * h,
            FOREARM_MASS_PER_M * self.body_mass,
            FOREARM_COM_PER_LENGTH,
            FOREARM_GYRATION_PER_LENGTH,
            0.035,
        )

    @property
    def hand(self) -> Segment:
        h = self.height
        return _segment(
            HAND_LENGTH_PER_H * h,
            HAND_MASS_PER_M * self.body_mass,
            HAND_COM_PER_LENGTH,
            HAND_GYRATION_PER_LENGTH,
            0.03,
        )

    @property
    def shoulder_width(self) -> float:
        """Distance between the two shoulder joint centres [m]."""
        return SHOULDER_WIDTH_PER_H * self.height

    @property
    def trunk_height(self) -> float:
        """Hip-joint midpoint to shoulder height along the trunk [m]."""
        return HIP_TO_SHOULDER_PER_H * self.height

    @property
    def shoulder_rest_deg(self) -> tuple[float, float, float]:
        """The ball shoulder's rest posture: the rest angles [deg] of its coordinates
        (abduction, flexion, rotation)."""
        a, f, r = (self._joint_map[n].rest_deg for n in SHOULDER_COORDINATES)
        return a, f, r

    def joint(self, name: str) -> JointSpec:
        """The :class:`JointSpec` called ``name``."""
        try:
            return self._joint_map[name]
        except KeyError:
            raise ParameterError(
                f"unknown patient joint {name!r}, expected one of {JOINT_NAMES}"
            ) from None

    def with_joint(self, name: str, **changes: object) -> PatientSpec:
        """A copy with one joint's properties changed, e.g. ``spec.with_joint('elbow_flexion', stiffness=8.0)``."""
        new = replace(self.joint(name), **changes)  # type: ignore[arg-type]
        return replace(self, joints=tuple(new if j.name == name else j for j in self.joints))


def trunk_rotation(spec: PatientSpec) -> np.ndarray:
    """``R_world_trunk`` (3, 3): yaw about world z, then forward lean, then side lean.

    At zero the trunk frame is the body frame: x to the patient's right, y forward, z up. A forward
    lean tilts z towards +y (a rotation of −lean about x); a side lean tilts z towards +x.
    """
    yaw = math.radians(spec.trunk_yaw_deg)
    lean = math.radians(spec.trunk_lean_deg)
    side = math.radians(spec.trunk_side_lean_deg)
    cz, sz = math.cos(yaw), math.sin(yaw)
    cl, sl = math.cos(-lean), math.sin(-lean)
    cs, ss = math.cos(side), math.sin(side)
    rz = np.array([[cz, -sz, 0.0], [sz, cz, 0.0], [0.0, 0.0, 1.0]])
    rx = np.array([[1.0, 0.0, 0.0], [0.0, cl, -sl], [0.0, sl, cl]])
    ry = np.array([[cs, 0.0, ss], [0.0, 1.0, 0.0], [-ss, 0.0, cs]])
    return rz @ rx @ ry


def hinge_range_deg(spec: PatientSpec, name: str) -> tuple[float, float]:
    """The stiff limits [deg] of hinge ``name``: its :class:`JointSpec` range, the elbow's narrowed
    to the patient's :class:`~rehablfd.patients.rom.RangeOfMotion`."""
    lo, hi = spec.joint(name).rom_deg
    if name == "elbow_flexion":
        lo, hi = max(lo, -spec.rom.elbow_extension_deg), min(hi, spec.rom.elbow_flexion_deg)
    return lo, hi


def joint_axis(name: str, side: float) -> tuple[float, float, float]:
    """Hinge axis of ``name`` in its body frame (aligned with the trunk at zero) for ``side`` ±1.

    Chosen so that the positive angle is the anatomical positive direction of docs/simulation.md;
    the left arm is the mirror image (axes along y and z flip sign).
    """
    right = {
        "elbow_flexion": (1.0, 0.0, 0.0),  # hanging forearm moves forward
        "forearm_pronation": (0.0, 0.0, 1.0),  # thumb moves medially
        "wrist_flexion": (0.0, 1.0, 0.0),  # fingers move towards the palm (medial at neutral)
        "wrist_deviation": (1.0, 0.0, 0.0),  # radial deviation (fingers towards the thumb side)
    }[name]
    if side > 0:
        return right
    return (right[0], -right[1], -right[2])
