"""What :func:`~rehablfd.perception.reconstruct.reconstruct` takes and gives: its parameters and
its result, the keypoints it needs and their indices."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from rehablfd.errors import ParameterError, RehabError
from rehablfd.perception.arm_fit import ArmFitParams
from rehablfd.perception.bones import BoneCheck, RaySolve
from rehablfd.perception.chest import ChestParams
from rehablfd.perception.gaps import GapPolicy
from rehablfd.perception.knuckles import KnuckleFit
from rehablfd.perception.lifting import SurfaceOffsets
from rehablfd.perception.limb_surface import ArmCapsules, PalmPlate
from rehablfd.perception.observe import ALL_KEYPOINTS
from rehablfd.perception.smoothing import SmoothingParams
from rehablfd.perception.wrist import HandWristFusion

Array = NDArray[np.float64]


class NoPersonError(RehabError):
    """No usable person in the recording."""


#: the joint / limb-axis pairs of ``ReconstructParams.axis_cost``
#: the arm's image within this of a trunk keypoint [m] makes that keypoint's depth the arm's
PLANE_CLEARANCE_M = 0.08
AXIS_COSTS = ("elbow/upper_arm", "elbow/forearm", "wrist/forearm")
#: where the body frame's origin comes from (``ReconstructParams.shoulder``)
SHOULDER_MODES = ("trunk", "keypoint")
#: where the body frame's yaw comes from (``ReconstructParams.trunk_yaw``)
TRUNK_YAW_MODES = ("chest", "keypoints")


@dataclass(frozen=True)
class ReconstructParams:
    arm: str = "right"
    body_frame: str = "first"
    #: 'first' body-frame orientation: averaged over this much of the clip's start [s]
    first_window_s: float = 0.5
    #: the exercising shoulder (the body frame's origin): ``'keypoint'``, the shoulder keypoint of
    #: every frame, or ``'trunk'``, a point fixed in the trunk, placed over the first window (the
    #: arm at rest) and carried along by the trunk's motion
    #: (:func:`~rehablfd.perception.body_frame.trunk_anchored_origin`). 'trunk' is the more
    #: accurate on the renders but not the default: the trunk-yaw invariance gets worse with it,
    #: and `rehab demo`'s strapped abduction patient halts in the passive calibration
    #: (docs/perception.md, "The shoulder fixed in the trunk and the knuckle wrist")
    shoulder: str = "keypoint"
    #: low-pass of the trunk-carried shoulder's path [Hz]: standing sway and weight shifts lie
    #: below ~1 Hz and the landmarks that carry the shoulder are noisy; a lower cut-off loses a
    #: sway (docs/perception.md, "Figures behind the defaults")
    trunk_cutoff_hz: float = 1.0
    #: with ``shoulder='keypoint'``: a shoulder reading nearer than the trunk-carried shoulder by
    #: more than this [m] is of something in front of it (the hand), and takes the carried range
    #: (:func:`~rehablfd.perception.reconstruct.shoulder.unoccluded_shoulder`); None: the reading as it is
    shoulder_occluder_m: float | None = 0.03
    #: a shoulder reading nearer than the trunk's frontal plane (other shoulder and hips) by more
    #: than this [m] is the arm in front of it, replaced by the plane's point before anything else
    #: (a reference that does not assume the clip starts with the arm away from the shoulder);
    #: None: off
    shoulder_plane_occluder_m: float | None = 0.06
    #: the body frame's turn about the trunk's long axis: ``'keypoints'``, the two shoulders'
    #: depth difference (the paper), or ``'chest'``, the plane of the chest's depth points
    #: (:mod:`~rehablfd.perception.chest`; the pitch and roll stay the keypoints'); where the
    #: chest gives no plane the keypoints' is kept, with a note
    trunk_yaw: str = "chest"
    chest: ChestParams = field(default_factory=ChestParams)
    gaps: GapPolicy = field(default_factory=GapPolicy)
    smoothing: SmoothingParams = field(default_factory=SmoothingParams)
    bones: BoneCheck = field(default_factory=BoneCheck)
    #: elbow / wrist ranges along their rays from depth, bone length and continuity
    #: (:func:`~rehablfd.perception.bones.solve_on_rays`); None: only the bone repair
    rays: RaySolve | None = field(default_factory=RaySolve)
    #: the constant offsets the observations were lifted with (undone for the capsule model)
    offsets: SurfaceOffsets = field(default_factory=SurfaceOffsets)
    #: the arm as capsules: surface-to-centre offsets from the limbs' orientation to the rays
    #: (:mod:`~rehablfd.perception.limb_surface`); None: the constant offsets
    capsules: ArmCapsules | None = field(default_factory=ArmCapsules)
    capsule_iterations: int = 2
    #: capsules for the occlusion test only (None: ``capsules``)
    occlusion_capsules: ArmCapsules | None = None
    #: the palm as a plate oriented by the knuckles, in the wrist's occlusion test
    #: (:func:`~rehablfd.perception.limb_surface.palm_offset`); None: the capsules alone
    palm: PalmPlate | None = None
    #: widen the wrist's bone term by the elbow's own spread along its ray
    propagate_sigma: bool = True
    #: a joint counts as hidden by its own arm when the capsule model's offset exceeds the
    #: constant one by more than this [m]
    occlusion_margin_m: float = 0.02
    knuckles: KnuckleFit = field(default_factory=KnuckleFit)
    #: correct the (fused) wrist with the hand's middle knuckle
    #: (:func:`~rehablfd.perception.wrist.refine_wrist`): the hand model's knuckles are its
    #: sharpest points, the body model's wrist lies up the forearm. Off by default: its gain on
    #: the renders does not hold on a second set, and the longer forearm it perceives makes
    #: `rehab demo`'s strapped patient time out in the assisted calibration (docs/perception.md,
    #: "The shoulder fixed in the trunk and the knuckle wrist")
    wrist_from_hand: bool = False
    #: the hand model's wrist landmark in place of the body model's where it passes the gate
    #: (:func:`~rehablfd.perception.wrist.fuse_hand_wrist`); None: the body model's wrist only
    hand_wrist: HandWristFusion | None = field(default_factory=HandWristFusion)
    #: fit the upper arm's and the forearm's axes to the depth points observe collected
    #: (``Observations.arm_points``, :func:`~rehablfd.perception.arm_fit.fit_arm_points`; the
    #: radii and the fit's settings); None: no axes (the pipeline without the limb-axis fit)
    arm_fit: ArmFitParams | None = field(default_factory=ArmFitParams)
    #: which joint is pulled towards which of those limb axes in the ray solve
    #: (``RaySolve.sigma_axis_m``), as ``joint/segment`` of ``elbow/upper_arm``,
    #: ``elbow/forearm``, ``wrist/forearm``; (): none (the pipeline before the fit). The elbow
    #: is not pulled towards the forearm's axis by default: on the renders that raised
    #: MediaPipe's elbow-flexion ROM error (docs/perception.md)
    axis_cost: tuple[str, ...] = ("elbow/upper_arm", "wrist/forearm")

    def __post_init__(self) -> None:
        if self.shoulder not in SHOULDER_MODES:
            raise ParameterError(
                f"ReconstructParams.shoulder must be one of {', '.join(SHOULDER_MODES)}, "
                f"got {self.shoulder!r}"
            )
        if self.trunk_yaw not in TRUNK_YAW_MODES:
            raise ParameterError(
                f"ReconstructParams.trunk_yaw must be one of {', '.join(TRUNK_YAW_MODES)}, "
                f"got {self.trunk_yaw!r}"
            )
        if not (np.isfinite(self.trunk_cutoff_hz) and self.trunk_cutoff_hz > 0):
            raise ParameterError(
                f"ReconstructParams.trunk_cutoff_hz must be > 0 Hz, got {self.trunk_cutoff_hz}"
            )
        bad = [c for c in self.axis_cost if c not in AXIS_COSTS]
        if bad:
            raise ParameterError(
                f"ReconstructParams.axis_cost: unknown {', '.join(map(repr, bad))}; "
                f"choose from {', '.join(AXIS_COSTS)}"
            )


@dataclass(frozen=True)
class Reconstruction:
    """Everything derived from the observations, over the kept frames ``kept`` (m frames)."""

    kept: NDArray[np.int64]  # indices into the observations
    times: Array  # (m,) [s] from the first kept frame
    points_camera: Array  # (m, k, 3) bridged + smoothed [m]
    bridged: NDArray[np.bool_]  # (m, k)
    R_camera_body: Array  # (m, 3, 3)
    origin_camera: Array  # (m, 3)
    wrist_position_body: Array  # (m, 3) [m]
    wrist_quat_body: Array  # (m, 4) w-x-y-z
    angles_deg: dict[str, Array]
    rom_deg: dict[str, float]
    upper_arm_m: float
    forearm_m: float
    valid_frames: int
    notes: tuple[str, ...]


def kp(name: str) -> int:
    """The index of keypoint ``name`` in :data:`~rehablfd.perception.observe.ALL_KEYPOINTS`."""
    return ALL_KEYPOINTS.index(name)


def required_keypoints(arm: str) -> tuple[str, ...]:
    """The keypoints every kept frame must have: the trunk's three and the arm's elbow and wrist."""
    return ("left_shoulder", "right_shoulder", "right_hip", f"{arm}_elbow", f"{arm}_wrist")
