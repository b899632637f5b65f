"""ArUco markers: detection, single-marker pose, and the wrist handle's grasp point.

A marker of side ``L`` [m] has its frame at its centre, x to the right and y up in the printed
image, z out of the printed face (towards a camera that sees it); its corners, in OpenCV's order
(top-left, top-right, bottom-right, bottom-left), are ``(-L/2, L/2, 0)``, ``(L/2, L/2, 0)``,
``(L/2, -L/2, 0)``, ``(-L/2, -L/2, 0)``. Corners are refined to sub-pixel accuracy
(``CORNER_REFINE_SUBPIX``); a pose is solved by IPPE (Collins & Bartoli, IJCV 2014): the square
solver for one marker, the planar solver for the corners of all the handle's markers at once
(they lie on one plate), then Levenberg-Marquardt refinement.

The **handle** (:class:`HandleMarkers`) is the cuff the patient wears at the wrist, which the robot
grasps: its frame is the grasp frame (= the TCP frame when grasped = the patient's wrist frame,
docs/conventions.md: x distal along the forearm, y towards the thumb, z = x × y), and each marker's
pose in it is known by construction (``T_grasp_marker``).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rehablfd.errors import ParameterError, RehabError
from rehablfd.geometry import frames
from rehablfd.perception.frames_io import Intrinsics

Array = NDArray[np.float64]

#: the dictionary of every marker and board in this project
ARUCO_DICTIONARY = "DICT_4X4_50"
#: distortion coefficients of a rectified stream (the D435's colour stream is delivered rectified)
NO_DISTORTION = np.zeros(5)


def aruco_dictionary():  # type: ignore[no-untyped-def]
    """The OpenCV ArUco dictionary :data:`ARUCO_DICTIONARY`."""
    import cv2

    return cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, ARUCO_DICTIONARY))


def marker_image(marker_id: int, side_px: int, margin_px: int = 0) -> NDArray[np.uint8]:
    """The printable marker ``marker_id`` as an (H, W) uint8 image: ``side_px`` of marker (black
    border included) plus a white ``margin_px`` on every side."""
    import cv2

    img = cv2.aruco.generateImageMarker(
        aruco_dictionary(), int(marker_id), int(side_px), borderBits=1
    )
    if margin_px > 0:
        img = cv2.copyMakeBorder(
            img, margin_px, margin_px, margin_px, margin_px, cv2.BORDER_CONSTANT, value=(255,)
        )
    return np.asarray(img, np.uint8)


def marker_corners(side_m: float) -> Array:
    """(4, 3) corners of a marker of side ``side_m`` [m] in its own frame, OpenCV's order."""
    h = side_m / 2.0
    return np.array([[-h, h, 0.0], [h, h, 0.0], [h, -h, 0.0], [-h, -h, 0.0]])


def camera_matrix(intrinsics: Intrinsics) -> Array:
    """The 3x3 pinhole matrix K [px]."""
    k = intrinsics
    return np.array([[k.fx, 0.0, k.cx], [0.0, k.fy, k.cy], [0.0, 0.0, 1.0]])


@dataclass(frozen=True, eq=False)
class MarkerDetection:
    """One detected marker: its id and its four corners (4, 2) [px], OpenCV's order."""

    marker_id: int
    corners_px: Array


def detect_markers(rgb: NDArray[np.uint8]) -> list[MarkerDetection]:
    """All markers of :data:`ARUCO_DICTIONARY` in an (H, W, 3) RGB image (sub-pixel corners)."""
    import cv2

    params = cv2.aruco.DetectorParameters()
    params.cornerRefinementMethod = cv2.aruco.CORNER_REFINE_SUBPIX
    detector = cv2.aruco.ArucoDetector(aruco_dictionary(), params)
    gray = cv2.cvtColor(np.ascontiguousarray(rgb), cv2.COLOR_RGB2GRAY)
    corners, ids, _ = detector.detectMarkers(gray)
    if ids is None:
        return []
    return [
        MarkerDetection(int(i), np.asarray(c, float).reshape(4, 2))
        for i, c in zip(ids.ravel(), corners)
    ]


def pose_from_rvec(rvec: ArrayLike, tvec: ArrayLike) -> Array:
    """``T`` (4, 4) from OpenCV's rotation vector and translation (object frame in the camera)."""
    import cv2

    return frames.transform(
        cv2.Rodrigues(np.asarray(rvec, float))[0], np.asarray(tvec, float).ravel()
    )


def marker_pose(det: MarkerDetection, side_m: float, intrinsics: Intrinsics) -> Array:
    """``T_cam_marker`` (4, 4) [m] of one detected marker of side ``side_m`` (IPPE square)."""
    import cv2

    ok, rvec, tvec = cv2.solvePnP(
        marker_corners(side_m),
        det.corners_px,
        camera_matrix(intrinsics),
        NO_DISTORTION,
        flags=cv2.SOLVEPNP_IPPE_SQUARE,
    )
    if not ok:
        raise RehabError(f"marker {det.marker_id}: no pose from its corners")
    return pose_from_rvec(rvec, tvec)


#: the cuff's shell around the distal forearm (grasp frame): centre and half-extents [m]; the
#: humanoid's distal forearm is 6.4 cm wide (thumb to little finger) and 4.4 cm thick
CUFF_CENTRE_GRASP = np.array([-0.065, 0.0, 0.0])
CUFF_HALF_M = np.array([0.035, 0.038, 0.030])


@dataclass(frozen=True, eq=False)
class HandleMarkers:
    """Markers on the wrist handle: ids, side [m] and pose of each in the grasp frame.

    The default is the project's cuff (:func:`default_marker_poses`): two 45 mm markers side by
    side (along the grasp frame's z) on one plate 6 cm proximal to the wrist and 6 cm above it on the
    thumb side, tilted 45° so that it faces distally and up (towards a camera in front of the
    patient and above a forearm held forward), and a **band** of four more, one on each face of the
    cuff's shell around the distal forearm (thumb side, dorsal, little-finger side, palmar), so that
    whichever way the forearm points, a camera in front of or beside the patient sees one or two
    faces of it (the plate alone is seen edge-on with the arm hanging or the forearm pointing across
    the body). ``cuff`` is the shell's box in the grasp frame: centre and half-extents [m] (what the
    simulated camera renders behind the band; None: no shell).
    """

    ids: tuple[int, ...] = (7, 11, 1, 2, 3, 4)
    side_m: float = 0.045
    T_grasp_markers: tuple[Array, ...] = field(default_factory=lambda: default_marker_poses())  # noqa: PLW0108 - defined below
    cuff: tuple[Array, Array] | None = field(
        default_factory=lambda: (CUFF_CENTRE_GRASP.copy(), CUFF_HALF_M.copy())
    )

    def __post_init__(self) -> None:
        if len(self.ids) != len(self.T_grasp_markers) or len(self.ids) == 0:
            raise ParameterError(
                f"HandleMarkers: {len(self.ids)} ids but {len(self.T_grasp_markers)} poses"
            )
        if len(set(self.ids)) != len(self.ids):
            raise ParameterError(f"HandleMarkers: repeated marker ids {list(self.ids)}")
        if not 0.005 <= self.side_m <= 0.5:
            raise ParameterError(f"HandleMarkers.side_m: expected 0.005..0.5 m, got {self.side_m}")

    def corners_grasp(self, marker_id: int) -> Array:
        """(4, 3) corners [m] of marker ``marker_id`` in the grasp frame."""
        t = self.T_grasp_markers[self.ids.index(marker_id)]
        return frames.apply(t, marker_corners(self.side_m))

    def plates(self) -> list[tuple[int, ...]]:
        """The ids grouped by plane: markers whose faces lie in one plane (normals within 1°,
        offsets within 1 mm), in the order of :attr:`ids`."""
        groups: list[list[int]] = []
        for i, t in enumerate(self.T_grasp_markers):
            for g in groups:
                t0 = self.T_grasp_markers[g[0]]
                n0 = t0[:3, 2]
                if (
                    n0 @ t[:3, 2] > np.cos(np.radians(1.0))
                    and abs(n0 @ (t[:3, 3] - t0[:3, 3])) < 1e-3
                ):
                    g.append(i)
                    break
            else:
                groups.append([i])
        return [tuple(self.ids[i] for i in g) for g in groups]


#: plate of the default handle in the grasp frame: centre [m] and normal (distal + thumb side)
PLATE_CENTRE_GRASP = np.array([-0.01, 0.065, 0.0])
MARKER_SPACING_M = 0.055
#: the band's markers lie 2 mm proud of the shell (their printed face)
BAND_PROUD_M = 0.002


def default_marker_poses() -> tuple[Array, ...]:
    """``T_grasp_marker`` of the default handle (see :class:`HandleMarkers`): the tilted plate's
    two markers (ids 7, 11), then the band (ids 1-4: thumb side +y, dorsal +z, little-finger
    side −y, palmar −z; each marker's x along the forearm, distal)."""
    z = np.array([1.0, 1.0, 0.0]) / np.sqrt(2.0)  # out of the plate: distal and up
    x = np.array([0.0, 0.0, 1.0])
    y = np.cross(z, x)
    r = np.column_stack((x, y, z))
    plate = tuple(
        frames.transform(r, PLATE_CENTRE_GRASP + s * MARKER_SPACING_M / 2.0 * x)
        for s in (-1.0, 1.0)
    )
    band = []
    ex = np.array([1.0, 0.0, 0.0])
    for normal in (
        np.array([0.0, 1.0, 0.0]),
        np.array([0.0, 0.0, 1.0]),
        np.array([0.0, -1.0, 0.0]),
        np.array([0.0, 0.0, -1.0]),
    ):
        centre = CUFF_CENTRE_GRASP + (np.abs(normal) @ CUFF_HALF_M + BAND_PROUD_M) * normal
        band.append(frames.transform(np.column_stack((ex, np.cross(normal, ex), normal)), centre))
    return plate + tuple(band)


@dataclass(frozen=True, eq=False)
class GraspObservation:
    """The handle seen in one image: ``T_cam_grasp`` (4, 4) [m], the ids used and the RMS
    reprojection error of the corners [px]."""

    T_cam_grasp: Array
    ids: tuple[int, ...]
    reprojection_px: float


def grasp_candidates(
    detections: list[MarkerDetection], handle: HandleMarkers, intrinsics: Intrinsics
) -> list[GraspObservation]:
    """The planar PnP solutions for ``T_cam_grasp``, each refined on all the handle's corners in
    view, best reprojection first.

    The markers of one plate (:meth:`HandleMarkers.plates`) lie in a plane, so IPPE returns the
    two poses a plane seen in perspective can have (mirror-like tilts about the line of sight); at
    ~1 m with 45 mm markers their reprojection errors are close, and the wrong one can win (a
    50-130° flip): :func:`grasp_pose` picks between them with the depth image. Every plate in view
    gives its two candidates; each is refined (Levenberg-Marquardt) on the corners of *all* the
    markers in view, so when two faces of the cuff are seen (not coplanar) the wrong tilt no longer
    fits the other face's corners.

    Raises
    ------
    RehabError
        None of the handle's markers is in the image (names the ids expected and those seen).
    """
    import cv2

    mine = [d for d in detections if d.marker_id in handle.ids]
    if not mine:
        seen = sorted({d.marker_id for d in detections})
        raise RehabError(
            f"the handle's markers {list(handle.ids)} are not in view (markers seen: {seen or 'none'})"
        )
    obj = np.concatenate([handle.corners_grasp(d.marker_id) for d in mine])
    img = np.concatenate([d.corners_px for d in mine])
    k = camera_matrix(intrinsics)
    ids = tuple(d.marker_id for d in mine)
    out: list[GraspObservation] = []
    for plate in handle.plates():
        on = [d for d in mine if d.marker_id in plate]
        if not on:
            continue
        # IPPE in the plate's own frame (its points at z = 0: OpenCV's IPPE misfits four coplanar
        # points off the z = 0 plane), then back to the grasp frame
        t_gp = handle.T_grasp_markers[handle.ids.index(plate[0])]
        p_obj = frames.apply(
            frames.invert(t_gp), np.concatenate([handle.corners_grasp(d.marker_id) for d in on])
        )
        p_obj[:, 2] = 0.0
        p_img = np.concatenate([d.corners_px for d in on])
        n, rvecs, tvecs, _ = cv2.solvePnPGeneric(
            p_obj, p_img, k, NO_DISTORTION, flags=cv2.SOLVEPNP_IPPE
        )
        for rvec_p, tvec_p in zip(rvecs[:n], tvecs[:n]):
            t0 = pose_from_rvec(rvec_p, tvec_p) @ frames.invert(t_gp)
            rvec, tvec = cv2.solvePnPRefineLM(
                obj,
                img,
                k,
                NO_DISTORTION,
                cv2.Rodrigues(t0[:3, :3])[0],
                t0[:3, 3].reshape(3, 1).copy(),
            )
            proj, _ = cv2.projectPoints(obj, rvec, tvec, k, NO_DISTORTION)
            rms = float(np.sqrt(np.mean(np.sum((proj.reshape(-1, 2) - img) ** 2, axis=1))))
            t = pose_from_rvec(rvec, tvec)
            if t[2, 3] > 0 and not any(_same_pose(t, o.T_cam_grasp) for o in out):
                out.append(GraspObservation(t, ids, rms))
    if not out:
        raise RehabError("the handle's markers: no pose from their corners")
    return sorted(out, key=lambda o: o.reprojection_px)


def _same_pose(a: Array, b: Array, tol_m: float = 1e-4, tol_deg: float = 0.05) -> bool:
    c = np.clip((np.trace(a[:3, :3].T @ b[:3, :3]) - 1.0) / 2.0, -1.0, 1.0)
    return bool(np.linalg.norm(a[:3, 3] - b[:3, 3]) < tol_m and np.degrees(np.arccos(c)) < tol_deg)


def grasp_pose(
    detections: list[MarkerDetection],
    handle: HandleMarkers,
    intrinsics: Intrinsics,
    depth: NDArray[np.float32] | None = None,
) -> GraspObservation:
    """``T_cam_grasp`` from the handle's markers among ``detections``.

    Without ``depth``: the planar PnP solution of smallest reprojection error. With ``depth``
    [m]: each candidate's distance is corrected (:func:`refine_distance_with_depth`) and the one
    whose plate agrees best with the measured depth is kept (the smallest spread of
    ``z_measured / z_predicted`` over the markers' pixels: a wrongly tilted plate makes that ratio
    vary across the markers).

    Raises
    ------
    RehabError
        None of the handle's markers is in the image (names the ids expected and those seen).
    """
    cands = grasp_candidates(detections, handle, intrinsics)
    cands = [
        c for c in cands if c.reprojection_px <= cands[0].reprojection_px + REPROJECTION_SLACK_PX
    ]
    if depth is None:
        return cands[0]
    scored = []
    for c in cands:
        ratios = _depth_ratios(c, detections, depth, handle, intrinsics)
        if ratios.size < MIN_DEPTH_PIXELS:
            scored.append((np.inf, c))
            continue
        s = float(np.median(ratios))
        t = c.T_cam_grasp.copy()
        t[:3, 3] *= s
        refined = GraspObservation(t, c.ids, c.reprojection_px)
        spread = float(
            np.median(np.abs(_depth_ratios(refined, detections, depth, handle, intrinsics) - 1.0))
        )
        scored.append((spread, refined))
    best = min(scored, key=lambda sc: sc[0])
    return best[1] if np.isfinite(best[0]) else cands[0]


#: candidates whose reprojection error exceeds the best one's by more than this [px] are not
#: considered (with two faces of the cuff in view the wrong tilt no longer fits)
REPROJECTION_SLACK_PX = 1.0
#: depth refinement: sample the marker's inner area, shrunk to this fraction about its centre
_DEPTH_AREA_SHRINK = 0.8
#: fewer valid depth pixels than this on the markers leave the PnP distance unchanged
MIN_DEPTH_PIXELS = 20


def _depth_ratios(
    obs: GraspObservation,
    detections: list[MarkerDetection],
    depth: NDArray[np.float32],
    handle: HandleMarkers,
    intrinsics: Intrinsics,
) -> Array:
    """``z_measured / z_predicted`` at the valid depth pixels inside the markers of ``obs``."""
    import cv2

    h, w = depth.shape
    kinv = np.linalg.inv(camera_matrix(intrinsics))
    ratios = []
    for det in (d for d in detections if d.marker_id in obs.ids):
        t_cm = obs.T_cam_grasp @ handle.T_grasp_markers[handle.ids.index(det.marker_id)]
        n, p0 = t_cm[:3, 2], t_cm[:3, 3]
        centre = det.corners_px.mean(axis=0)
        quad = centre + _DEPTH_AREA_SHRINK * (det.corners_px - centre)
        mask = np.zeros((h, w), np.uint8)
        cv2.fillConvexPoly(mask, np.round(quad).astype(np.int32), (1,))
        vv, uu = np.nonzero(mask)
        z = depth[vv, uu].astype(float)
        ok = z > 0
        rays = (kinv @ np.vstack((uu[ok], vv[ok], np.ones(int(ok.sum()))))).T
        ratios.append(z[ok] / ((n @ p0) / (rays @ n)))
    return np.concatenate(ratios) if ratios else np.zeros(0)


def refine_distance_with_depth(
    obs: GraspObservation,
    detections: list[MarkerDetection],
    depth: NDArray[np.float32],
    handle: HandleMarkers,
    intrinsics: Intrinsics,
) -> GraspObservation:
    """Correct the PnP distance of ``obs`` with the depth image.

    The corners fix the bearing and the orientation of the handle well, but the distance along
    the viewing ray poorly (a marker of 30 px: a 0.1 px corner error is ~0.3 % of the distance).
    Scaling the whole handle about the camera centre by ``s`` leaves every projection unchanged,
    so the depth image fixes ``s``: for each valid depth pixel ``(u, v)`` inside a marker, the
    plane of the PnP solution predicts ``z_pred = (n · p0) / (n · K^-1 (u, v, 1))``, and
    ``s = median(z_measured / z_pred)``; the refined pose is ``(R, s t)``.
    """
    r = _depth_ratios(obs, detections, depth, handle, intrinsics)
    if r.size < MIN_DEPTH_PIXELS:
        return obs
    t = obs.T_cam_grasp.copy()
    t[:3, 3] *= float(np.median(r))
    return GraspObservation(t, obs.ids, obs.reprojection_px)


#: the multi-view grasp refinement: corner noise [px] and the depth-corrected distance's error [m]
CORNER_NOISE_PX = 0.3
DEPTH_PRIOR_M = 0.004


def refine_grasp_multiview(
    T_base_grasp: Array,
    views: list[tuple[Array, list[MarkerDetection]]],
    handle: HandleMarkers,
    intrinsics: Intrinsics,
    depth_origins: list[Array] | None = None,
) -> tuple[Array, Array]:
    """The handle's pose that best reprojects its marker corners into *all* views at once.

    ``views`` holds, per view, the camera pose ``T_base_cam`` (4, 4) [m] and the detections of
    the handle's markers in it. Starting from ``T_base_grasp`` (e.g. the mean of the single-view
    poses), the six pose parameters minimise the corners' reprojection errors in every view
    (Levenberg-Marquardt, :func:`scipy.optimize.least_squares`). One view fixes the handle's
    bearing to a fraction of a pixel but its distance only through the depth image (a few mm of
    correlated D435 noise); views from directions ~50° apart fix each other's distance by
    triangulation. Views from nearly one direction do not, so each view's depth-corrected grasp
    origin (``depth_origins``, base frame, one per view) enters too, along that view's ray only,
    with the weight of :data:`DEPTH_PRIOR_M` against :data:`CORNER_NOISE_PX`. Returns the pose and
    the RMS reprojection error of each view [px].
    """
    from scipy.optimize import least_squares
    from scipy.spatial.transform import Rotation

    k = camera_matrix(intrinsics)
    data = []
    for t_bc, dets in views:
        mine = [d for d in dets if d.marker_id in handle.ids]
        if mine:
            obj = np.concatenate([handle.corners_grasp(d.marker_id) for d in mine])
            img = np.concatenate([d.corners_px for d in mine])
            data.append((frames.invert(np.asarray(t_bc, float)), obj, img))
    if not data:
        raise RehabError("the handle's markers: no view to refine the grasp pose with")
    priors = []
    for (t_bc, _), p_d in zip(views, depth_origins or []):
        ray = np.asarray(p_d, float) - np.asarray(t_bc, float)[:3, 3]
        priors.append((ray / np.linalg.norm(ray), np.asarray(p_d, float)))
    r0, p0 = np.asarray(T_base_grasp, float)[:3, :3], np.asarray(T_base_grasp, float)[:3, 3]

    def pose(x: Array) -> Array:
        return frames.transform(Rotation.from_rotvec(x[:3]).as_matrix() @ r0, p0 + x[3:])

    def per_view(x: Array) -> list[Array]:
        t = pose(x)
        out = []
        for t_cb, obj, img in data:
            pc = frames.apply(t_cb @ t, obj)
            uv = (k @ pc.T).T
            out.append((uv[:, :2] / uv[:, 2:3] - img).ravel())
        return out

    def residuals(x: Array) -> Array:
        reproj = np.concatenate(per_view(x)) / CORNER_NOISE_PX
        p = p0 + x[3:]
        return np.concatenate([reproj, [(ray @ (p - p_d)) / DEPTH_PRIOR_M for ray, p_d in priors]])

    sol = least_squares(residuals, np.zeros(6), method="lm", x_scale=np.r_[[0.01] * 3, [0.005] * 3])
    rms = np.array([float(np.sqrt(np.mean(r.reshape(-1, 2) ** 2) * 2)) for r in per_view(sol.x)])
    return pose(sol.x), rms
