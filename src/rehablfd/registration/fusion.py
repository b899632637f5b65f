"""Several views -> one registration in the base frame, with its uncertainty.

View ``i`` was taken with the flange at ``T_base_flange_i``; with the hand-eye mount
``X = T_flange_wrist_cam`` its measurements map to the base frame as
``T_base_body_i = T_base_flange_i X T_cam_body_i`` (and likewise the grasp frame). Fusion:

- which view measures what: a view's obliquity is the angle between its optical axis and the
  patient's backward direction (−y_body); the trunk's orientation is fused from the views within
  :data:`FRONTAL_MAX_DEG` (both shoulders seen squarely), the origin from all views; a view that
  does not see the handle keeps its skeleton;
- the grasp pose from the views that see the handle (with three or more, a pose more than
  :data:`OUTLIER_GRASP_M` or :data:`OUTLIER_GRASP_DEG` from their medoid is not used), then refined
  on the marker corners of all of them at once
  (:func:`~rehablfd.registration.markers.refine_grasp_multiview`) when ``intrinsics`` are given;
- the limb length per view in the base frame, ``|S − E_i| + |E_i − W|`` with ``S`` the mean
  shoulder (body origin) of the frontal views (within :data:`FRONTAL_MAX_DEG`; all views if none)
  and ``W`` the fused grasp point, from the views that see both bones across (:func:`foreshortening` at most
  :data:`MAX_FORESHORTENING`; else the least foreshortened view); with three or more, a limb
  length more than :data:`OUTLIER_LIMB_M` from their median is not used;
- the body origin: the mean of the views' shoulder keypoints (``origin="caps"``: of the side
  views' shoulder-cap centres, docs/registration.md);
- positions: the mean; orientations: the chordal mean (the rotation nearest ``sum R_i``, SVD
  projection; Hartley et al., IJCV 2013, §5.3);
- with three or more views, a view whose body origin lies more than :data:`OUTLIER_ORIGIN_M` from
  the median of the views is rejected as inconsistent (``view_ids`` name the views in the
  messages);
- trunk axis: with ``trunk_axis="gravity"`` (the default) the body frame's z is the base frame's
  vertical made orthogonal to the fused shoulder line x (the UR5e stands on the floor, so base z
  is up): the hip keypoint's depth is unreliable with the exercising forearm in front of the hip
  (on the simulated views it tilts z by ~25°, docs/registration.md), so trunk lean is not
  measured; ``"hip"`` keeps the skeleton's own z (shoulders and right hip, paper §III-A);
- uncertainty: the standard error of the mean (sample std / sqrt(n); for one view, NaN) of the
  origin [m], the trunk yaw [deg], the limb length [m] and the grasp point [m].
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import NDArray

from rehablfd.errors import ParameterError, RehabError
from rehablfd.perception.frames_io import Intrinsics
from rehablfd.registration.arm_axes import ArmAxesParams, ArmJoints, cap_sphere, elbow_from_lines
from rehablfd.registration.markers import HandleMarkers, refine_grasp_multiview
from rehablfd.registration.result import Registration
from rehablfd.registration.skeleton import ViewMeasurement

Array = NDArray[np.float64]
OUTLIER_ORIGIN_M = 0.04
OUTLIER_LIMB_M = 0.04
OUTLIER_GRASP_M = 0.01
OUTLIER_GRASP_DEG = 5.0
FRONTAL_MAX_DEG = 35.0
#: the multi-view grasp pose is kept when it reprojects into every view within this [px]
MULTIVIEW_MAX_RMS_PX = 1.5
#: a view measures the limb length when both bones make more than 60° with its ray to the elbow
MAX_FORESHORTENING = 0.5


def foreshortening(cam: Array, s: Array, e: Array, w: Array) -> float:
    """The larger ``|cos|`` of the angles between the ray from ``cam`` to the elbow ``e`` and the
    upper arm ``s -> e`` / the forearm ``e -> w`` (0: both seen across, 1: one points at the camera)."""
    ray = np.asarray(e, float) - np.asarray(cam, float)
    ray /= np.linalg.norm(ray)
    u = np.asarray(e, float) - np.asarray(s, float)
    f = np.asarray(w, float) - np.asarray(e, float)
    return float(max(abs(ray @ u) / np.linalg.norm(u), abs(ray @ f) / np.linalg.norm(f)))


def obliquity_deg(T_cam_body: Array) -> float:
    """Angle [deg] between the camera's optical axis and the patient's backward direction."""
    return float(np.degrees(np.arccos(np.clip(-T_cam_body[2, 1], -1.0, 1.0))))


def _select(angles: list[float], ok: object) -> list[int]:
    chosen = [i for i, a in enumerate(angles) if ok(a)]  # type: ignore[operator]
    return chosen or list(range(len(angles)))


@dataclass(frozen=True, eq=False)
class CameraRegistration:
    """The fused registration (base frame) and what it rests on.

    Attributes
    ----------
    T_base_body : (4, 4) body frame in the base frame [m].
    T_base_grasp : (4, 4) the handle's grasp frame (where the TCP must grasp) [m].
    limb_length_m, upper_arm_m, forearm_m : [m].
    arm : ``'right'`` or ``'left'``.
    n_views : views used.
    rejected : one line per view not used, with its reason.
    origin_sem_m, yaw_sem_deg, limb_sem_m, grasp_sem_m : standard errors of the mean (NaN: 1 view).
    """

    T_base_body: Array
    T_base_grasp: Array
    limb_length_m: float
    upper_arm_m: float
    forearm_m: float
    arm: str
    n_views: int
    rejected: tuple[str, ...]
    origin_sem_m: float
    yaw_sem_deg: float
    limb_sem_m: float
    grasp_sem_m: float

    def registration(self, patient_id: str) -> Registration:
        """The :class:`~rehablfd.registration.result.Registration` (what ``rehab run`` reads)."""
        return Registration(patient_id, self.T_base_body.copy(), self.limb_length_m, self.arm)


def chordal_mean(rotations: Sequence[Array]) -> Array:
    """The rotation nearest (Frobenius) to ``sum R_i``."""
    u, _, vt = np.linalg.svd(np.sum(np.asarray(rotations, float), axis=0))
    return u @ np.diag([1.0, 1.0, float(np.linalg.det(u @ vt))]) @ vt


def _gravity_up(x: Array) -> Array:
    """Body rotation with x along the shoulder line (made horizontal) and z the base vertical."""
    z = np.array([0.0, 0.0, 1.0])
    xh = x - (x @ z) * z
    xh /= np.linalg.norm(xh)
    return np.column_stack((xh, np.cross(z, xh), z))


def _angle_deg(r: Array) -> float:
    return float(np.degrees(np.arccos(np.clip((np.trace(r) - 1.0) / 2.0, -1.0, 1.0))))


def _pose_gap(a: Array, b: Array) -> float:
    """Distance between two poses in units of the outlier thresholds."""
    return (
        float(np.linalg.norm(a[:3, 3] - b[:3, 3])) / OUTLIER_GRASP_M
        + _angle_deg(a[:3, :3].T @ b[:3, :3]) / OUTLIER_GRASP_DEG
    )


def _sem(values: Array) -> float:
    v = np.asarray(values, float)
    if len(v) < 2:
        return float("nan")
    return float(np.sqrt(np.sum(np.var(v, axis=0, ddof=1))) / np.sqrt(len(v)))


def _pose(r: Array, p: Array) -> Array:
    t = np.eye(4)
    t[:3, :3], t[:3, 3] = r, p
    return t


def fuse_views(
    measurements: Sequence[ViewMeasurement],
    T_base_flanges: Sequence[Array],
    T_flange_cam: Array,
    arm: str,
    rejected: Sequence[str] = (),
    trunk_axis: str = "gravity",
    view_ids: Sequence[int] | None = None,
    intrinsics: Intrinsics | None = None,
    handle: HandleMarkers | None = None,
    origin: str = "keypoints",
) -> CameraRegistration:
    """Fuse per-view measurements (module docstring). :class:`RehabError` when no view is usable,
    listing every rejection. ``origin``: ``"keypoints"`` (the default) or ``"caps"`` (the side
    views' shoulder-cap centres, :func:`_origins`)."""
    if trunk_axis not in ("gravity", "hip"):
        raise ParameterError(f"trunk_axis must be 'gravity' or 'hip', got {trunk_axis!r}")
    if origin not in ("keypoints", "caps"):
        raise ParameterError(f"origin must be 'keypoints' or 'caps', got {origin!r}")
    rej = list(rejected)
    to_base = [np.asarray(f) @ T_flange_cam for f in T_base_flanges]
    bodies = [t @ m.T_cam_body for t, m in zip(to_base, measurements)]
    keep = list(range(len(measurements)))
    ids = list(view_ids) if view_ids is not None else keep.copy()
    if len(keep) >= 3:
        med_o = np.median([b[:3, 3] for b in bodies], axis=0)
        for i in list(keep):
            d_o = float(np.linalg.norm(bodies[i][:3, 3] - med_o))
            if d_o > OUTLIER_ORIGIN_M:
                rej.append(
                    f"view {ids[i]}: inconsistent with the others (body origin {d_o * 100:.1f} cm from "
                    "their median)"
                )
                keep.remove(i)
    if not keep:
        raise RehabError("registration: no usable view (" + "; ".join(rej) + ")")
    no_grasp = [
        f"view {ids[i]}: {measurements[i].grasp_rejected}"
        for i in keep
        if measurements[i].T_cam_grasp is None
    ]
    with_grasp = [i for i in keep if measurements[i].T_cam_grasp is not None]
    if not with_grasp:
        raise RehabError(
            "registration: no view gives the grasp point (" + "; ".join(rej + no_grasp) + ")"
        )
    rej += [f"{line}: not used for the grasp point" for line in no_grasp]
    g = [to_base[i] @ measurements[i].T_cam_grasp for i in with_grasp]  # type: ignore[operator]
    g_ids = [ids[i] for i in with_grasp]
    use_g = list(range(len(g)))
    if len(g) >= 3:  # grasp outliers (a marker pose flipped or partly hidden): against the medoid
        cost = np.array([[_pose_gap(a, b) for b in g] for a in g])
        ref = g[int(np.argmin(cost.sum(axis=1)))]
        for i in range(len(g)):
            d_g = float(np.linalg.norm(g[i][:3, 3] - ref[:3, 3]))
            a_g = _angle_deg(ref[:3, :3].T @ g[i][:3, :3])
            if d_g > OUTLIER_GRASP_M or a_g > OUTLIER_GRASP_DEG:
                rej.append(
                    f"view {g_ids[i]}: grasp pose inconsistent with the others ({d_g * 1e3:.0f} mm, "
                    f"{a_g:.0f} deg), not used for it"
                )
                use_g.remove(i)
    g_views = [with_grasp[i] for i in use_g]
    g = [g[i] for i in use_g]
    grasp_p = np.array([t[:3, 3] for t in g])
    T_grasp = _pose(chordal_mean([t[:3, :3] for t in g]), grasp_p.mean(axis=0))
    if intrinsics is not None and len(g_views) >= 2:  # all views' corners at once (triangulation)
        hm = handle or HandleMarkers()
        seen = [(to_base[i], list(measurements[i].handle_detections)) for i in g_views]
        refined, rms = refine_grasp_multiview(T_grasp, seen, hm, intrinsics, [t[:3, 3] for t in g])
        if np.all(rms <= MULTIVIEW_MAX_RMS_PX):
            T_grasp = refined
        else:
            rej.append(
                f"multi-view grasp refinement not used (reprojection {np.max(rms):.1f} px in a view, "
                f"more than {MULTIVIEW_MAX_RMS_PX} px): the mean of the views kept"
            )
    w = T_grasp[:3, 3]
    b = [bodies[i] for i in keep]
    ms = [measurements[i] for i in keep]
    angles = [obliquity_deg(m.T_cam_body) for m in ms]
    front = _select(angles, lambda a: a <= FRONTAL_MAX_DEG)
    # the arm's lengths in the base frame: each joint from the views that see it best: the shoulder
    # from the frontal views (both shoulders squarely), each view's elbow, the fused wrist (grasp point)
    s_front = np.mean([b[i][:3, 3] for i in front], axis=0)
    elbows = [_apply(to_base[i], measurements[i].keypoint(f"{arm}_elbow")) for i in keep]
    uppers = np.array([float(np.linalg.norm(e - s_front)) for e in elbows])
    fores = np.array([float(np.linalg.norm(w - e)) for e in elbows])
    # the views that see both bones across (not foreshortened): from the fused joints
    e_med = np.median(elbows, axis=0)
    s_mean = np.mean([bb[:3, 3] for bb in b], axis=0)
    cams = [to_base[i][:3, 3] for i in keep]
    fore = [foreshortening(c, s_mean, e_med, w) for c in cams]
    side = [i for i, c in enumerate(fore) if c <= MAX_FORESHORTENING]
    if not side:
        side = [int(np.argmin(fore))]
    for i, c in enumerate(fore):
        if i not in side:
            rej.append(
                f"view {ids[keep[i]]}: sees the arm foreshortened (|cos| {c:.2f} between a bone and the "
                f"viewing ray, more than {MAX_FORESHORTENING}), not used for the limb length"
            )
    uppers, fores, side = _arm_from_depth(
        ms, [to_base[i] for i in keep], w, side, uppers, fores, [ids[i] for i in keep], rej
    )
    if len(side) >= 3:  # limb-length outliers among the views that measure it
        med_l = float(np.median(uppers[side] + fores[side]))
        for i in list(side):
            if abs(uppers[i] + fores[i] - med_l) > OUTLIER_LIMB_M:
                rej.append(
                    f"view {ids[keep[i]]}: limb length {uppers[i] + fores[i]:.3f} m inconsistent with the "
                    f"others (median {med_l:.3f} m), not used for it"
                )
                side.remove(i)
    origins = np.array([t[:3, 3] for t in b])
    origin_point = origins.mean(axis=0)
    if origin == "caps":
        origin_point, origins = _cap_origin(
            ms, [to_base[i] for i in keep], angles, origin_point, origins
        )
    yaws = np.degrees(np.unwrap([np.arctan2(b[i][1, 0], b[i][0, 0]) for i in front]))
    limbs = uppers[side] + fores[side]
    r_body = chordal_mean([b[i][:3, :3] for i in front])
    if trunk_axis == "gravity":
        r_body = _gravity_up(r_body[:, 0])
    return CameraRegistration(
        T_base_body=_pose(r_body, origin_point),
        T_base_grasp=T_grasp,
        limb_length_m=float(limbs.mean()),
        upper_arm_m=float(uppers[side].mean()),
        forearm_m=float(fores[side].mean()),
        arm=arm,
        n_views=len(keep),
        rejected=tuple(rej),
        origin_sem_m=_sem(origins),
        yaw_sem_deg=_sem(yaws),
        limb_sem_m=_sem(limbs),
        grasp_sem_m=_sem(grasp_p),
    )


def joint_shoulder(
    ms: Sequence[ViewMeasurement],
    to_base: Sequence[Array],
    views: Sequence[int],
    params: ArmAxesParams | None = None,
) -> Array | None:
    """The shoulder centre (3,) [base frame] of the views ``views`` that measured a shoulder cap:
    the centre of one sphere through all their caps' points (the views see the cap from different
    directions, which a single view's sphere, its centre and radius correlated along the view,
    lacks: per patient +2.2 ± 1.3 mm high as the mean of the views' centres, +0.0 ± 0.8 mm fitted
    together, docs/registration.md); the mean of their centres when the joint fit is refused or the
    caps' points are not kept; None when no view measured one."""
    caps: list[tuple[ArmJoints, Array]] = []
    for i in views:
        joints = ms[i].arm
        if joints is not None and joints.has_shoulder:
            caps.append((joints, to_base[i]))
    if not caps:
        return None
    centres = np.array([_apply(t, a.shoulder) for a, t in caps])
    pts = [(t[:3, :3] @ a.cap_points.T).T + t[:3, 3] for a, t in caps if len(a.cap_points)]
    if len(pts) == len(caps):
        fit, _ = cap_sphere(
            np.vstack(pts),
            centres.mean(axis=0),
            float(np.mean([a.cap_radius_m for a, _ in caps])),
            params or ArmAxesParams(),
        )
        if fit is not None:
            return fit.centre
    return np.asarray(centres.mean(axis=0), float)


def _cap_origin(
    ms: Sequence[ViewMeasurement],
    to_base: Sequence[Array],
    angles: Sequence[float],
    origin: Array,
    origins: Array,
) -> tuple[Array, Array]:
    """With ``origin="caps"``: the body origin from the shoulder caps of the side views (obliquity
    beyond :data:`FRONTAL_MAX_DEG`) that measured one (:func:`joint_shoulder`: no keypoint height
    enters) and the per-view cap centres for its standard error; without any, the keypoints'
    ``origin`` and ``origins`` as given. Not the default: with the accurate origin, ``rehab
    simulate``'s straight-arm abduction start is out of the simulated arm's reach for a limb length
    estimated even a few mm long (docs/registration.md)."""
    views = [i for i, a in enumerate(angles) if a > FRONTAL_MAX_DEG]
    s = joint_shoulder(ms, to_base, views)
    if s is None:
        return origin, origins
    centres = np.array(
        [
            _apply(to_base[i], ms[i].arm.shoulder)
            for i in views  # type: ignore[union-attr]
            if ms[i].arm is not None and ms[i].arm.has_shoulder
        ]
    )  # type: ignore[union-attr]
    return s, centres


def _arm_from_depth(
    ms: Sequence[ViewMeasurement],
    to_base: Sequence[Array],
    w: Array,
    side: list[int],
    uppers: Array,
    fores: Array,
    ids: Sequence[int],
    rej: list[str],
) -> tuple[Array, Array, list[int]]:
    """The arm's lengths of the views in ``side`` from their depth geometry
    (:mod:`rehablfd.registration.arm_axes`), in the base frame: the shoulder ``S`` the centre of
    one sphere through all their shoulder caps' points (:func:`joint_shoulder`), each view's elbow
    where the line ``S -> P_u`` and the forearm's line through the fused grasp point ``w`` meet.
    When no view in ``side`` has it, the keypoints' ``uppers``, ``fores`` are kept (and ``rej``
    says so); else only the views that have it measure the limb length."""
    up, fo = uppers.copy(), fores.copy()
    ok: list[int] = []
    why: list[str] = []
    s = joint_shoulder(ms, to_base, side)
    for i in side:
        joints = ms[i].arm
        if s is None or joints is None or not joints.ok:
            why.append(
                f"view {ids[i]}: {'not measured' if joints is None else joints.reason or 'no shoulder cap'}"
            )
            continue
        pu, pf = (_apply(to_base[i], p) for p in (joints.upper_point, joints.fore_point))
        e, _, _, reason = elbow_from_lines(s, pu, w, pf)
        if reason:
            why.append(f"view {ids[i]}: elbow: {reason}")
            continue
        up[i], fo[i] = float(np.linalg.norm(e - s)), float(np.linalg.norm(w - e))
        ok.append(i)
    if not ok:
        rej += [
            f"{line}: the arm's depth geometry is not usable, limb length from the keypoints"
            for line in why
        ]
        return uppers, fores, side
    rej += [
        f"{line}: the arm's depth geometry is not usable, not used for the limb length"
        for line in why
    ]
    return up, fo, ok


def _apply(t: Array, p: Array) -> Array:
    """``t`` (4, 4) applied to the point ``p`` (3,)."""
    return np.asarray(t[:3, :3] @ np.asarray(p, float) + t[:3, 3], float)


def with_limb_from(
    at_start: CameraRegistration, standard: CameraRegistration
) -> CameraRegistration:
    """``at_start`` (the body frame and the grasp, measured in the exercise's start posture) with
    the arm's lengths of ``standard`` (measured in the standard posture: elbow at 90°, forearm
    forward, thumb up; docs/registration.md). ``rejected`` lists both, the standard posture's
    lines prefixed."""
    if at_start.arm != standard.arm:
        raise ParameterError(
            f"with_limb_from: the start posture's arm is {at_start.arm!r}, the standard "
            f"posture's {standard.arm!r}"
        )
    return replace(
        at_start,
        limb_length_m=standard.limb_length_m,
        upper_arm_m=standard.upper_arm_m,
        forearm_m=standard.forearm_m,
        limb_sem_m=standard.limb_sem_m,
        rejected=at_start.rejected + tuple(f"standard posture, {r}" for r in standard.rejected),
    )
