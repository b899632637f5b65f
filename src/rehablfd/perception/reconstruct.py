"""From per-frame observations to the body-frame 6-DoF wrist trajectory (pure numpy, no I/O).

Steps (paper §III-A, with the choices docs/perception.md explains):

1. **Trim** leading / trailing frames where the arm or the trunk is not seen.
2. **Fuse** the hand model's wrist landmark with the body model's (:mod:`~rehablfd.perception.wrist`);
   **place** the elbow and the wrist on their pixel rays from the depth readings, the bone lengths
   and continuity, with the arm modelled as capsules for the surface offsets and self-occlusion
   (:mod:`~rehablfd.perception.bones`, :mod:`~rehablfd.perception.limb_surface`).
3. **Bridge** short dropouts of every required keypoint (:mod:`~rehablfd.perception.gaps`);
   a longer loss is an error naming the frames and why (not detected / no depth). Hand landmarks
   are optional: a long hand loss only leaves pronation undefined there.
4. **Smooth** every 3D keypoint series with the zero-phase low-pass of
   :mod:`~rehablfd.perception.smoothing` (orientations are built from smoothed points, so they
   are smooth and quaternion-safe by construction).
5. **Body frame** (:mod:`~rehablfd.perception.body_frame`), first-frame or per-frame.
6. **Arm kinematics** (:mod:`~rehablfd.perception.limbs`): joint angles, wrist frame.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from rehablfd.errors import ParameterError, RehabError
from rehablfd.geometry import quaternion as quat
from rehablfd.patients.arm_model import CHART_ANGLES, arm_angles_from_joints
from rehablfd.perception.arm_fit import (
    ArmFitParams,
    fit_arm_points,
    pack_axes,
    point_segment_distance,
)
from rehablfd.perception.body_frame import body_frames, check_arm, to_body, trunk_anchored_origin
from rehablfd.perception.bones import BoneCheck, RaySolve, bone_length, repair_bone, solve_on_rays
from rehablfd.perception.chest import ChestParams, chest_turn, fit_plane, turned_about_z
from rehablfd.perception.frames_io import Intrinsics
from rehablfd.perception.gaps import GapPolicy, KeypointLostError, bridge_gaps, format_runs, runs
from rehablfd.perception.knuckles import KnuckleFit, thumb_directions
from rehablfd.perception.lifting import SurfaceOffsets
from rehablfd.perception.limb_surface import ArmCapsules, PalmPlate, joint_offsets, palm_offset
from rehablfd.perception.limbs import arm_kinematics, range_of_motion
from rehablfd.perception.observe import ALL_KEYPOINTS, Observations
from rehablfd.perception.smoothing import SmoothingParams, lowpass_zero_phase
from rehablfd.perception.wrist import HandWristFusion, fuse_hand_wrist, refine_wrist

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
    #: accurate on the renders (MediaPipe wrist RMS 3.56 -> 3.07 cm on one set, 4.13 -> 4.11 on
    #: another; ROM error 2.92 -> 2.26° and 2.68 -> 1.61°; YOLO's ROM error 13.8 -> 3.6°) but not
    #: yet the default: MediaPipe's yaw pairs get worse (2.47 -> 2.76, 3.16 -> 3.65 cm) and with it
    #: `rehab demo`'s abduction patient halted at 50.6 N in the passive calibration
    #: (docs/perception.md)
    shoulder: str = "keypoint"
    #: low-pass of the trunk-carried shoulder's path [Hz]: standing sway and weight shifts lie
    #: below ~1 Hz and the landmarks that carry the shoulder are noisy (on the renders 0.5 Hz lost
    #: a 0.7 Hz, 2 cm forward-back sway: 1.57 cm wrist RMS against 1.16 cm at 1 Hz; 1-3 Hz give
    #: the same figures on still clips)
    trunk_cutoff_hz: float = 1.0
    #: with ``shoulder='keypoint'``: a shoulder reading nearer than the trunk-carried shoulder by
    #: more than this [m] is of something in front of it (the hand), and takes the carried range
    #: (:func:`_unoccluded_shoulder`); None: the reading as it is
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
    #: sharpest points (1-3 px on the renders, the body model's wrist 4-12 px up the forearm).
    #: Off by default: on one set of renders it takes MediaPipe's wrist RMS from 3.07 to 2.42 cm
    #: (with shoulder='trunk'), on a second one from 4.11 to 4.13 cm and the oracle's up, and the
    #: longer forearm it perceives made `rehab demo`'s strapped patient time out in the assisted
    #: calibration (docs/perception.md)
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
            raise ParameterError(f"ReconstructParams.shoulder must be one of {', '.join(SHOULDER_MODES)}, "
                                 f"got {self.shoulder!r}")
        if self.trunk_yaw not in TRUNK_YAW_MODES:
            raise ParameterError(f"ReconstructParams.trunk_yaw must be one of {', '.join(TRUNK_YAW_MODES)}, "
                                 f"got {self.trunk_yaw!r}")
        if not (np.isfinite(self.trunk_cutoff_hz) and self.trunk_cutoff_hz > 0):
            raise ParameterError(f"ReconstructParams.trunk_cutoff_hz must be > 0 Hz, got {self.trunk_cutoff_hz}")
        bad = [c for c in self.axis_cost if c not in AXIS_COSTS]
        if bad:
            raise ParameterError(f"ReconstructParams.axis_cost: unknown {', '.join(map(repr, bad))}; "
                                 f"choose from {', '.join(AXIS_COSTS)}")


@dataclass(frozen=True)
class Reconstruction:
    """Everything derived from the observations, over the kept frames ``kept`` (m frames)."""

    kept: NDArray[np.int64]          # indices into the observations
    times: Array                     # (m,) [s] from the first kept frame
    points_camera: Array             # (m, k, 3) bridged + smoothed [m]
    bridged: NDArray[np.bool_]       # (m, k)
    R_camera_body: Array             # (m, 3, 3)
    origin_camera: Array             # (m, 3)
    wrist_position_body: Array       # (m, 3) [m]
    wrist_quat_body: Array           # (m, 4) w-x-y-z
    angles_deg: dict[str, Array]
    rom_deg: dict[str, float]
    upper_arm_m: float
    forearm_m: float
    valid_frames: int
    notes: tuple[str, ...]


def _k(name: str) -> int:
    return ALL_KEYPOINTS.index(name)


def required_keypoints(arm: str) -> tuple[str, ...]:
    return ("left_shoulder", "right_shoulder", "right_hip", f"{arm}_elbow", f"{arm}_wrist")


def _why(obs: Observations, k: int, idx: NDArray[np.int64], hidden: NDArray[np.bool_] | None = None) -> str:
    """'not detected in 12, no depth in 30' for keypoint ``k`` over observation indices ``idx``."""
    uv = obs.uv[idx, k]
    w, h = obs.intrinsics.width, obs.intrinsics.height
    outside = np.isfinite(uv).all(axis=1) & ((uv[:, 0] < 0) | (uv[:, 0] > w - 1) | (uv[:, 1] < 0) | (uv[:, 1] > h - 1))
    no_depth = int((obs.no_depth[idx, k] & ~outside).sum())
    out_of_view = int((obs.no_depth[idx, k] & outside).sum())
    no_person = int((obs.people[idx] == 0).sum())
    skipped = int((obs.people[idx] < 0).sum())
    behind = int(hidden[idx, k].sum()) if hidden is not None else 0
    other = len(idx) - no_depth - out_of_view - no_person - behind - skipped
    parts = []
    if out_of_view:
        parts.append(f"outside the image (the camera does not frame the arm there) in {out_of_view}")
    if behind:
        parts.append(f"hidden behind something in front of the arm in {behind}")
    if no_person:
        parts.append(f"no person in {no_person}")
    if other:
        parts.append(f"not detected in {other}")
    if no_depth:
        parts.append(f"no depth at the joint in {no_depth}")
    return ", ".join(parts)


def _smooth_finite_runs(series: Array, fps: float, params: SmoothingParams) -> Array:
    """Low-pass each run of finite rows separately; NaN rows stay NaN."""
    out = series.copy()
    ok = np.all(np.isfinite(series), axis=1)
    for a, b in runs(ok):
        out[a:b + 1] = lowpass_zero_phase(series[a:b + 1], fps, params)
    return out


def _thumb_directions(obs: Observations, kept: NDArray[np.int64], pts: Array, arm: str,
                      params: ReconstructParams) -> Array:
    """Thumb-side direction per kept frame (camera frame), bridged and smoothed; NaN: no hand."""
    ik, pk = _k("index_mcp"), _k("pinky_mcp")
    raw = obs.points_camera[kept]
    forearm = pts[:, _k(f"{arm}_wrist")] - pts[:, _k(f"{arm}_elbow")]
    centre = np.where(np.isfinite(pts[:, _k("middle_mcp")]), pts[:, _k("middle_mcp")], 0.5 * (pts[:, ik] + pts[:, pk]))
    seen = np.all(np.isfinite(obs.uv[kept][:, [ik, pk]]), axis=(1, 2)) & (obs.confidence[kept, ik] >= 0.0)
    n = thumb_directions(forearm, centre, np.where(seen[:, None], obs.uv[kept, ik], np.nan),
                         np.where(seen[:, None], obs.uv[kept, pk], np.nan), raw[:, ik, 2] - raw[:, pk, 2],
                         obs.intrinsics, params.knuckles)
    ok = np.all(np.isfinite(n), axis=1)
    if ok.sum() < 2:
        return n
    times = obs.timestamps[kept]
    try:
        n, _ = bridge_gaps(times, n, obs.frame_indices[kept], "hand", params.gaps)
    except KeypointLostError:
        pass  # long hand losses stay NaN: pronation undefined there (noted by the caller)
    n = _smooth_finite_runs(n, obs.fps, params.smoothing)
    return n / np.linalg.norm(n, axis=1, keepdims=True)


def _solve_bone(parents: Array, reading: Array, times: Array, length: float, rays: RaySolve,
                occluded: NDArray[np.bool_] | None = None, parent_sigma: Array | None = None,
                focal_px: float | None = None, axes: tuple[tuple[Array, Array], ...] = ()) -> tuple[Array, Array]:
    """:func:`solve_on_rays`, twice: the bone length re-measured on the frames whose reading agrees."""
    for _ in range(2):
        solved, inlier, sigma = solve_on_rays(parents, reading, times, length, rays, occluded, parent_sigma, focal_px,
                                              axes)
        if occluded is not None:
            inlier &= ~occluded
        length = bone_length(parents, solved, inlier) if inlier.sum() >= 3 else length
    return solved, sigma


def _unoccluded_shoulder(raw: Array, smoothed: Array, carried: Array, times: Array, frames: NDArray[np.int64],
                         fps: float, params: ReconstructParams, notes: list[str]) -> Array:
    """The shoulder keypoint (m, 3) [m] without the readings of something in front of it.

    A reading (``raw``, before bridging and smoothing) nearer than the trunk-carried shoulder
    (``carried``) by more than ``params.shoulder_occluder_m`` is an occluder's: an occluder only
    reads nearer, and a hand or forearm passing in front of the shoulder does (4.6 cm on the
    renders, MediaPipe, rotation at −20°). Those readings are dropped and the keypoint bridged
    and smoothed again (``smoothed`` is the series before); over a gap longer than the gap rule
    allows, the keypoint keeps its pixel and takes the carried range. Its pixel, and so its rise
    with the raised arm, is the keypoint's throughout.
    """
    margin = params.shoulder_occluder_m
    if margin is None:
        return smoothed
    hidden = _occluded_readings(raw, carried, margin)
    if not hidden.any():
        return smoothed
    note = (f"shoulder: the depth read something in front of it in frames {format_runs(frames, runs(hidden))}; "
            "those readings were dropped")
    if note not in notes:
        notes.append(note)
    r_tr = np.linalg.norm(carried, axis=1)
    r_s = np.linalg.norm(smoothed, axis=1)
    moved = smoothed / r_s[:, None] * r_tr[:, None]  # the keypoint's pixel at the carried range
    cleaned = raw.copy()
    cleaned[hidden] = np.nan
    try:
        cleaned, _ = bridge_gaps(times, cleaned, frames, "shoulder", params.gaps)
    except KeypointLostError:
        cleaned = raw.copy()
        cleaned[hidden] = moved[hidden]
    rest = ~np.all(np.isfinite(cleaned), axis=1)  # at the clip's ends, where nothing bridges
    cleaned[rest] = moved[rest]
    return _smooth_finite_runs(cleaned, fps, params.smoothing)


def _occluded_readings(raw: Array, carried: Array, margin_m: float) -> NDArray[np.bool_]:
    """Frames whose reading (m, 3) [m] is nearer the camera than ``carried`` by more than ``margin_m``."""
    r_raw = np.linalg.norm(raw, axis=1)
    r_tr = np.linalg.norm(carried, axis=1)
    return np.isfinite(r_raw) & np.isfinite(r_tr) & (r_tr - r_raw > margin_m)


def _arm_covers(points: Array, out: Array, arm: str, intrinsics: Intrinsics, clearance_m: float) -> NDArray[np.bool_]:
    """Frames where the image of the exercising arm (the upper arm's distal half, the forearm, the
    hand) passes within ``clearance_m`` of ``points`` (m, 3) [m] (at the points' depth)."""
    def px(q: Array) -> Array:
        return np.column_stack((intrinsics.fx * q[:, 0] / q[:, 2] + intrinsics.cx,
                                intrinsics.fy * q[:, 1] / q[:, 2] + intrinsics.cy))
    s, e, w = (out[:, _k(f"{arm}_{j}")] for j in ("shoulder", "elbow", "wrist"))
    hand = np.where(np.isfinite(out[:, _k("middle_mcp")]), out[:, _k("middle_mcp")], w)
    chain = [0.5 * (s + e), e, w, hand]
    target = px(points)
    radius = clearance_m * intrinsics.fx / points[:, 2]
    covered = np.zeros(len(points), dtype=bool)
    for a, b in itertools.pairwise(chain):
        d = point_segment_distance(target, px(a), px(b))
        covered |= np.nan_to_num(d, nan=np.inf) < radius
    return covered


def _shoulder_on_trunk_plane(raw: Array, trunk: dict[str, Array], arm: str) -> Array:
    """The exercising shoulder's pixel ray (``raw`` (m, 3) [m]) met with the trunk's frontal plane:
    the plane through the other shoulder spanned by the hips' lateral axis and the trunk's up
    (other shoulder minus the hips' midpoint). The shoulders lie in it when the thorax turns with
    the pelvis; an arm held in front of the shoulder (a reach or a horizontal sweep that starts
    forward) cannot move it, unlike the shoulder's own depth reading or a reference placed over
    the clip's first frames. NaN where a point is missing or the ray runs along the plane."""
    other = "left" if arm == "right" else "right"
    s_o = trunk[f"{other}_shoulder"]
    lateral = trunk[f"{arm}_hip"] - trunk[f"{other}_hip"]
    up = s_o - 0.5 * (trunk["left_hip"] + trunk["right_hip"])
    normal = np.cross(lateral, up)
    normal /= np.linalg.norm(normal, axis=1, keepdims=True)
    d = raw / np.linalg.norm(raw, axis=1, keepdims=True)
    den = np.sum(normal * d, axis=1)
    t = np.sum(normal * s_o, axis=1) / np.where(np.abs(den) > 0.2, den, np.nan)
    return d * t[:, None]


def _clear_shoulder_before_arm(out: Array, times: Array, frames: NDArray[np.int64], fps: float,
                               intrinsics: Intrinsics, params: ReconstructParams, first_window: int,
                               notes: list[str]) -> None:
    """The exercising shoulder's readings of something in front of it replaced (in place) before
    the elbow is placed from it.

    A hand reaching towards the camera passes in front of its own shoulder: the shoulder then reads
    the hand, up to an arm's length nearer, and the elbow solved at the upper arm's length from
    that point lands on the root behind it, at the true shoulder (the upper arm collapses, the
    limb length and the path follow). The trunk keypoints do not depend on the arm, so the trunk
    frame, the trunk-carried shoulder and the occluder test (:func:`_unoccluded_shoulder`) can run
    first; the readings it drops take its bridged values. A trunk too incomplete for this is left
    to the main pass, which reports it.
    """
    if params.shoulder_occluder_m is None:
        return
    arm = params.arm
    other = "left" if arm == "right" else "right"
    trunk: dict[str, Array] = {}
    for name in ("left_shoulder", "right_shoulder", "left_hip", "right_hip"):
        series = out[:, _k(name)].copy()
        try:
            series, _ = bridge_gaps(times, series, frames, name.replace("_", " "), params.gaps)
        except KeypointLostError:
            return
        trunk[name] = _smooth_finite_runs(series, fps, params.smoothing)
    sk = _k(f"{arm}_shoulder")
    if params.shoulder_plane_occluder_m is not None:
        on_plane = _shoulder_on_trunk_plane(out[:, sk], trunk, arm)
        # the plane needs the other shoulder and the hips themselves: not where the arm covers one
        carriers_covered = np.zeros(len(out), dtype=bool)
        for name in (f"{other}_shoulder", "left_hip", "right_hip"):
            carriers_covered |= _arm_covers(out[:, _k(name)], out, arm, intrinsics, PLANE_CLEARANCE_M)
        on_plane[carriers_covered] = np.nan
        # an occluder of the shoulder is the arm itself: its image must cover the shoulder's
        hidden = (_occluded_readings(out[:, sk], on_plane, params.shoulder_plane_occluder_m)
                  & _arm_covers(out[:, sk], out, arm, intrinsics, PLANE_CLEARANCE_M))
        if hidden.any():
            notes.append(f"shoulder: the arm covered it in frames {format_runs(frames, runs(hidden))}; placed on "
                         "the plane of the other shoulder and the hips there")
            out[hidden, sk] = on_plane[hidden]
            series, _ = bridge_gaps(times, out[:, sk].copy(), frames, "shoulder", params.gaps)
            trunk[f"{arm}_shoulder"] = _smooth_finite_runs(series, fps, params.smoothing)
    rot, origin = body_frames(trunk["left_shoulder"], trunk["right_shoulder"], trunk["right_hip"], arm,
                              params.body_frame, frames, first_window=first_window)
    carriers = np.stack([trunk[n] for n in (f"{other}_shoulder", "left_hip", "right_hip")], axis=1)
    try:
        carried = trunk_anchored_origin(trunk[f"{arm}_shoulder"], carriers, rot, first_window)
    except RehabError:
        return
    carried = lowpass_zero_phase(carried, fps, SmoothingParams(cutoff_hz=params.trunk_cutoff_hz))
    hidden = _occluded_readings(out[:, sk], carried, params.shoulder_occluder_m)
    if hidden.any():
        cleaned = _unoccluded_shoulder(out[:, sk], origin, carried, times, frames, fps, params, notes)
        out[hidden, sk] = cleaned[hidden]


def _placed_span(out: Array, obs: Observations, kept: NDArray[np.int64], req: list[int],
                 hidden: NDArray[np.bool_], params: ReconstructParams, notes: list[str]) -> slice:
    """The kept frames from the first to the last one with every required joint of ``out`` placed.

    After bridging, only the clip's ends can lack a required joint (a reading dropped there has
    no neighbour on one side to bridge from): those frames are dropped with a note naming the
    joint; too few left is an error that names the joint and the frames.
    """
    fr = obs.frame_indices[kept]
    unplaced = ~np.all(np.isfinite(out[:, req]), axis=2)  # (m, len(req))
    placed = ~unplaced.any(axis=1)
    worst = int(np.argmax(unplaced.sum(axis=0)))
    name = ALL_KEYPOINTS[req[worst]].replace("_", " ")
    good = np.flatnonzero(placed)
    if good.size < params.gaps.min_frames:
        raise KeypointLostError(
            f"{name} could not be placed in frames {format_runs(fr, runs(unplaced[:, worst]))}: only {good.size} "
            f"of {len(kept)} frames have every arm and trunk joint, at least {params.gaps.min_frames} needed; "
            f"{_why(obs, req[worst], kept[unplaced[:, worst]], hidden)} frames"
        )
    notes.append(f"{name} could not be placed at the clip's ends (frames {format_runs(fr, runs(~placed))}): "
                 "those frames were dropped")
    return slice(int(good[0]), int(good[-1]) + 1)


def _chest_yaw(rot: Array, obs: Observations, kept: NDArray[np.int64], params: ReconstructParams,
               first_window: int, times: Array, notes: list[str]) -> Array:
    """The body rotations (m, 3, 3) with their yaw from the chest's plane
    (:func:`~rehablfd.perception.chest.chest_turn`).

    'first': one plane through the first window's points. 'per-frame': a plane per frame with
    chest points, the turn it asks for (about each frame's z) interpolated over the frames
    without one (the body model skipped, ``pose_rate_hz``) and low-passed like the keypoints, so
    the frame does not jump between the chest's yaw and the keypoints'. The keypoints' yaw where
    the chest gives no plane (too few points, too few of them on it, or a turn beyond
    ``max_yaw_change_deg``), with a note.
    """
    c = params.chest
    if obs.chest_points is None:
        notes.append("trunk yaw: no chest points were collected; the keypoints' yaw is used")
        return rot
    pts = obs.chest_points[kept].astype(float)

    def turn(points: Array, r: Array) -> float:
        """The signed turn [rad] about ``r``'s z to the chest's plane; NaN: no plane."""
        p = points.reshape(-1, 3)
        p = p[np.all(np.isfinite(p), axis=1)]
        if len(p) < c.min_points:
            return float("nan")
        normal, share = fit_plane(p)
        if share < c.min_inlier_share:
            return float("nan")
        a = chest_turn(r, normal)
        return a if abs(a) <= np.radians(c.max_yaw_change_deg) else float("nan")

    if params.body_frame == "first":
        a = np.full(len(kept), turn(pts[:min(first_window, len(kept))], rot[0]))
        if not np.isfinite(a[0]):
            notes.append("trunk yaw: the chest gave no plane in the first window; the keypoints' yaw is used")
            return rot
    else:
        seen = np.any(np.isfinite(pts[:, :, 0]), axis=1)  # frames the body model ran on
        a = np.array([turn(pts[i], rot[i]) if seen[i] else np.nan for i in range(len(kept))])
        ok = np.isfinite(a)
        if not ok.any():
            notes.append("trunk yaw: the chest gave no plane in any frame; the keypoints' yaw is used")
            return rot
        if (seen & ~ok).any():
            notes.append(f"trunk yaw: the chest gave no plane in {int((seen & ~ok).sum())} of {int(seen.sum())} "
                         "frames with the body model; interpolated there")
        a = np.interp(times, times[ok], a[ok])
        a = lowpass_zero_phase(a[:, None], obs.fps, params.smoothing)[:, 0]
    return turned_about_z(rot, a)


def _fit_axes(points: NDArray[np.float32], out: Array, arm: str, params: ArmFitParams) -> Array:
    """(m, 2, 6) upper-arm and forearm axes (point [m], unit direction; NaN: none) of each kept
    frame's depth points (m, 2, P, 4), started from the lifted bones of ``out`` (m, k, 3)."""
    ks = [_k(f"{arm}_{j}") for j in ("shoulder", "elbow", "wrist")]
    axes = np.full((len(points), 2, 6), np.nan)
    for i in np.flatnonzero(np.any(np.isfinite(points[:, :, 0, 0]), axis=1)):
        axes[i] = pack_axes(fit_arm_points(points[i], tuple(out[i, ks]), params))  # type: ignore[arg-type]
    return axes


def _place_arm(out: Array, times: Array, from_bone: NDArray[np.bool_], focal_px: float,
               params: ReconstructParams, axes: Array | None = None) -> tuple[int, dict[int, NDArray[np.bool_]]]:
    """Elbow, then wrist of ``out`` (m, k, 3) (in place): bone repair, then the ray solve.

    1. :func:`~rehablfd.perception.bones.repair_bone` drops readings that would have to move
       farther than a body can (something in front of the arm) and gives the median length;
    2. :func:`~rehablfd.perception.bones.solve_on_rays` with the constant surface offsets;
    3. ``capsule_iterations`` times: the capsule model (:mod:`~rehablfd.perception.limb_surface`)
       of the skeleton found so far gives each reading its surface-to-centre offset, and marks the
       frames where the arm itself lies in front of the joint (the reading there only bounds the
       range) unless observe took the depth from the bone's own surface; solve again.

    Returns (readings moved onto the bone sphere by the repair, {keypoint: dropped frames}).
    """
    arm = params.arm
    chain = (("shoulder", "elbow"), ("elbow", "wrist"))
    readings: dict[str, Array] = {}
    lengths: dict[str, float] = {}
    dropped_by: dict[int, NDArray[np.bool_]] = {}
    repaired = 0
    sig: Array | None = None  # spread of the parent's range along its ray [m]

    def parent_sigma(child: str) -> Array | None:
        return sig if child == "wrist" and params.propagate_sigma else None

    def axis_terms(child: str) -> tuple[tuple[Array, Array], ...]:
        if axes is None:
            return ()
        segs = [i for i, seg in enumerate(("upper_arm", "forearm")) if f"{child}/{seg}" in params.axis_cost]
        return tuple((axes[:, i, :3], axes[:, i, 3:]) for i in segs)

    for parent, child in chain:
        pk, ck = _k(f"{arm}_{parent}"), _k(f"{arm}_{child}")
        reading = out[:, ck].copy()
        out[:, ck], bad, med = repair_bone(out[:, pk], reading, times, params.bones)
        dropped = bad & ~np.all(np.isfinite(out[:, ck]), axis=1)
        reading[dropped] = np.nan
        readings[child], lengths[child], dropped_by[ck] = reading, med, dropped
        repaired += int((bad & ~dropped).sum())
        if params.rays is not None:
            out[:, ck], sig = _solve_bone(out[:, pk], reading, times, med, params.rays, None, parent_sigma(child), focal_px,
                                          axis_terms(child))
    if params.rays is None or params.capsules is None:
        return repaired, dropped_by
    sk, ek, wk = (_k(f"{arm}_{j}") for j in ("shoulder", "elbow", "wrist"))
    for _ in range(params.capsule_iterations):
        off = dict(zip(("elbow", "wrist"), joint_offsets(out[:, sk], out[:, ek], out[:, wk], params.capsules)))
        wide = (dict(zip(("elbow", "wrist"), joint_offsets(out[:, sk], out[:, ek], out[:, wk], params.occlusion_capsules)))
                if params.occlusion_capsules is not None else dict(off))
        if params.palm is not None:
            plate = palm_offset(out[:, ek], out[:, wk], out[:, _k("index_mcp")], out[:, _k("pinky_mcp")], params.palm)
            wide["wrist"] = np.fmax(wide["wrist"], plate)
        for parent, child in chain:
            pk, ck = _k(f"{arm}_{parent}"), _k(f"{arm}_{child}")
            r_const = params.offsets.for_keypoint(f"{arm}_{child}")
            o = np.where(np.isfinite(off[child]), off[child], r_const)
            # a reading taken from the bone's own surface (observe) is the joint's, not the occluder's
            ow = np.where(np.isfinite(wide[child]), wide[child], r_const)
            occ = (ow > r_const + params.occlusion_margin_m) & ~from_bone[:, ck]
            o = np.where(from_bone[:, ck] | occ, r_const, o)
            r = readings[child]
            t_centre = np.linalg.norm(r, axis=1)
            relifted = r * ((t_centre - r_const + o) / t_centre)[:, None]
            out[:, ck], sig = _solve_bone(out[:, pk], relifted, times, lengths[child], params.rays, occ,
                                          parent_sigma(child), focal_px, axis_terms(child))
    return repaired, dropped_by


def reconstruct(obs: Observations, params: ReconstructParams = ReconstructParams()) -> Reconstruction:
    """The body-frame wrist trajectory and joint angles from ``obs`` (see the module docstring).

    Raises
    ------
    NoPersonError
        Nobody (or no complete arm + trunk) is seen in any frame.
    KeypointLostError
        A required keypoint is lost for longer than ``params.gaps.max_gap_s``; names the frames.
    """
    arm = check_arm(params.arm)
    n = obs.n_frames
    frames_all = obs.frame_indices
    if not np.any(obs.people > 0):
        raise NoPersonError(f"no person detected in any of the {n} frames (frames {frames_all[0]}-{frames_all[-1]})")
    req = [_k(nm) for nm in required_keypoints(arm)]
    pts = obs.points_camera
    seen = np.all(np.isfinite(pts[:, req]), axis=2)  # (n, len(req))
    complete = np.all(seen, axis=1)
    if not complete.any():
        worst = int(np.argmin(seen.sum(axis=0)))
        name = required_keypoints(arm)[worst].replace("_", " ")
        raise NoPersonError(
            f"the {arm} arm and trunk are never all seen with depth in the {n} frames; {name}: "
            f"{_why(obs, req[worst], np.arange(n))}"
        )
    first, last = int(np.flatnonzero(complete)[0]), int(np.flatnonzero(complete)[-1])
    kept = np.arange(first, last + 1)
    notes: list[str] = []
    if first > 0 or last < n - 1:
        notes.append(f"arm or trunk not seen in frames outside {frames_all[first]}-{frames_all[last]}; those were dropped")
    if kept.size < params.gaps.min_frames:
        raise KeypointLostError(
            f"the {arm} arm and trunk are seen together in only {kept.size} frames "
            f"({frames_all[first]}-{frames_all[last]}); at least {params.gaps.min_frames} needed"
        )
    times = obs.timestamps[kept] - obs.timestamps[kept[0]]
    fr = frames_all[kept]
    out = pts[kept].copy()
    if params.hand_wrist is not None:
        wk, hk = _k(f"{arm}_wrist"), _k("hand_wrist")
        hand = out[:, hk]
        # re-offset the hand landmark's reading to the wrist's surface-to-centre offset
        t_h = np.linalg.norm(hand, axis=1, keepdims=True)
        hand = hand / t_h * (t_h - params.offsets.for_keypoint("hand_wrist") + params.offsets.for_keypoint(f"{arm}_wrist"))
        uv = obs.uv[kept]
        out[:, wk], hand_used = fuse_hand_wrist(times, out[:, wk], hand, uv[:, wk], uv[:, hk], uv[:, _k(f"{arm}_elbow")],
                                           params.hand_wrist)
        if hand_used.any():
            notes.append(f"wrist: body and hand model landmarks fused in {int(hand_used.sum())} of {len(kept)} frames")
    wk = _k(f"{arm}_wrist")
    fused_wrist = out[:, wk].copy()
    if params.wrist_from_hand:
        out[:, wk], _ = refine_wrist(times, out[:, wk], out[:, _k(f"{arm}_elbow")], out[:, _k("middle_mcp")])
    from_bone = (np.zeros(out.shape[:2], dtype=bool) if obs.depth_from_bone is None
                 else obs.depth_from_bone[kept].copy())
    if params.hand_wrist is not None:
        from_bone[hand_used, _k(f"{arm}_wrist")] = False
    hidden = np.zeros(pts.shape[:2], dtype=bool)  # depth far off the arm: something in front
    axes = (_fit_axes(obs.arm_points[kept], out, arm, params.arm_fit)
            if params.arm_fit is not None and obs.arm_points is not None and params.axis_cost else None)
    focal = 0.5 * (obs.intrinsics.fx + obs.intrinsics.fy)
    # the limb lengths from the arm placed without the axes' pull and with the wrist before the
    # knuckle refinement, between the shoulder keypoint of each frame (not the trunk-anchored one):
    # the pull trades a hidden joint's range for bone length (it shortened MediaPipe's
    # shoulder-rotation limb by 2-3 cm), and the body model's keypoints are off up the arm
    # together, which their distances cancel and a corrected joint alone does not (MediaPipe's
    # forearm +0.3 to +4.8 cm with the refined wrist, docs/perception.md)
    unpulled = out.copy() if (axes is not None or params.wrist_from_hand) else None
    if unpulled is not None:
        unpulled[:, wk] = fused_wrist
    first_window = max(1, round(params.first_window_s * obs.fps))
    _clear_shoulder_before_arm(out, times, fr, obs.fps, obs.intrinsics, params, first_window, notes)
    if unpulled is not None:
        unpulled[:, _k(f"{arm}_shoulder")] = out[:, _k(f"{arm}_shoulder")]
    repaired, dropped = _place_arm(out, times, from_bone, focal, params, axes)
    if unpulled is not None:
        _place_arm(unpulled, times, from_bone, focal, params, None)
    for ck, d in dropped.items():
        hidden[kept[d], ck] = True
    if repaired:
        notes.append(f"{repaired} elbow/wrist depth readings inconsistent with the bone lengths were moved along their rays")
    raw_shoulder = out[:, _k(f"{arm}_shoulder")].copy()  # as read, before bridging and smoothing
    bridged = np.zeros(out.shape[:2], dtype=bool)
    for k, name in enumerate(ALL_KEYPOINTS):
        if not np.any(np.isfinite(out[:, k, 0])):
            continue
        label = name.replace("_", " ")
        try:
            out[:, k], bridged[:, k] = bridge_gaps(times, out[:, k], fr, label, params.gaps)
        except KeypointLostError as exc:
            if k in req:
                missing = kept[~np.all(np.isfinite(out[:, k]), axis=1)]
                raise KeypointLostError(f"{exc}; {_why(obs, k, missing, hidden)} frames") from None
            if name in ("index_mcp", "pinky_mcp"):
                lost = ~np.all(np.isfinite(pts[kept, k]), axis=1)
                notes.append(f"hand ({label}) not seen in frames {format_runs(fr, runs(lost))}: pronation undefined there")
    placed = np.all(np.isfinite(out[:, req]), axis=(1, 2))
    if not placed.all():
        # bridging fills interior gaps only: a joint dropped at the clip's ends stays unplaced there
        sl = _placed_span(out, obs, kept, req, hidden, params, notes)
        kept, times, fr, out, bridged = kept[sl], times[sl] - times[sl][0], fr[sl], out[sl], bridged[sl]
        raw_shoulder = raw_shoulder[sl]
        if unpulled is not None:
            unpulled = unpulled[sl]
    for k in range(out.shape[1]):
        out[:, k] = _smooth_finite_runs(out[:, k], obs.fps, params.smoothing)
    many = obs.people[kept] > 1
    if many.any():
        notes.append(
            f"{int(obs.people[kept].max())} people in view in frames {format_runs(fr, runs(many))}; "
            "following the one nearest the camera"
        )
    n_cam = _thumb_directions(obs, kept, out, arm, params)
    rot, origin = body_frames(out[:, _k("left_shoulder")], out[:, _k("right_shoulder")], out[:, _k("right_hip")],
                              arm, params.body_frame, fr, first_window=first_window)
    if params.trunk_yaw == "chest":
        rot = _chest_yaw(rot, obs, kept, params, first_window, times, notes)
    if params.shoulder == "trunk" or params.shoulder_occluder_m is not None:
        other = "left" if arm == "right" else "right"
        carriers = np.stack([out[:, _k(n)] for n in (f"{other}_shoulder", "left_hip", "right_hip")], axis=1)
        try:
            carried = trunk_anchored_origin(out[:, _k(f"{arm}_shoulder")], carriers, rot, first_window)
        except RehabError:
            if params.shoulder == "trunk":
                raise
            carried = None  # no trunk to carry a shoulder with: the keypoint as it is
        if carried is not None:
            carried = lowpass_zero_phase(carried, obs.fps, SmoothingParams(cutoff_hz=params.trunk_cutoff_hz))
            if params.shoulder == "trunk":
                origin = carried
            else:
                origin = _unoccluded_shoulder(raw_shoulder, origin, carried, times, fr, obs.fps, params, notes)
        out[:, _k(f"{arm}_shoulder")] = origin
    body = to_body(out, rot, origin)
    n_body = np.einsum("nji,nj->ni", rot, n_cam)
    w_body = body[:, _k(f"{arm}_wrist")]
    kin = arm_kinematics(body[:, _k(f"{arm}_shoulder")], body[:, _k(f"{arm}_elbow")], w_body,
                         w_body + n_body, w_body, arm)
    q = quat.make_continuous(np.array([quat.from_matrix(r) for r in kin.wrist]))
    angles = dict(kin.angles_deg)
    chart = arm_angles_from_joints(body[:, _k(f"{arm}_shoulder")], body[:, _k(f"{arm}_elbow")], w_body, arm)
    angles.update({k: v for k, v in chart.as_dict().items() if k in CHART_ANGLES})
    raw_ok = complete[kept]
    limbs = out if unpulled is None else unpulled
    upper = np.linalg.norm(limbs[:, _k(f"{arm}_elbow")] - limbs[:, _k(f"{arm}_shoulder")], axis=1)
    fore = np.linalg.norm(limbs[:, _k(f"{arm}_wrist")] - limbs[:, _k(f"{arm}_elbow")], axis=1)
    if unpulled is not None:
        raw_ok = raw_ok & np.isfinite(upper) & np.isfinite(fore)
    return Reconstruction(
        kept=kept, times=times, points_camera=out, bridged=bridged, R_camera_body=rot, origin_camera=origin,
        wrist_position_body=body[:, _k(f"{arm}_wrist")], wrist_quat_body=q, angles_deg=angles,
        rom_deg=range_of_motion(angles), upper_arm_m=float(np.median(upper[raw_ok])),
        forearm_m=float(np.median(fore[raw_ok])), valid_frames=int(raw_ok.sum()), notes=tuple(notes),
    )
