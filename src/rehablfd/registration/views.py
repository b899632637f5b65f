"""The one view loop of the registration, for any :class:`~rehablfd.registration.camera.WristCamera`.

``rehab register`` on the UR5e and the simulated registration (:mod:`rehablfd.sim.cameras.wrist.register`)
run the same steps:

1. :func:`capture_views` — move the camera to each viewing pose and capture a view (frame,
   intrinsics, flange pose);
2. :func:`calibrate_from_views` — hand-eye calibration from views of the ChArUco board; or
3. :func:`register_from_views` — measure the patient in every view
   (:func:`rehablfd.registration.skeleton.measure_view`) and fuse the views with the calibrated
   mount (:func:`rehablfd.registration.fusion.fuse_views`); a rejected view is listed in the result.

The clinic's two steps (docs/registration.md) are :func:`capture_two_postures` and
:func:`register_two_postures`: the limb length from views of the patient in the standard posture,
the body frame and the handle from views in the exercise's start posture.
"""

from __future__ import annotations

from collections.abc import Callable

from rehablfd.errors import RehabError
from rehablfd.perception.frames_io import Intrinsics
from rehablfd.registration.camera import CapturedView, WristCamera
from rehablfd.registration.charuco import BoardSpec, board_pose
from rehablfd.registration.fusion import CameraRegistration, fuse_views, with_limb_from
from rehablfd.registration.handeye import HandEye, calibrate_hand_eye
from rehablfd.registration.people import StillImagePose
from rehablfd.registration.skeleton import ViewMeasurement, ViewRejected, measure_view

Say = Callable[[str], None]
#: the posture in which the limb length is measured (docs/registration.md, "Clinic workflow")
STANDARD_POSTURE = "elbow at 90 deg, forearm forward, thumb up, the handle on the wrist"
#: what each view should see
VIEW_TARGET = "the patient's whole upper body and the handle (alternate front and side)"


def _silent(_: str) -> None:
    return None


def capture_views(
    camera: WristCamera, n_views: int, say: Say = _silent, what: str = VIEW_TARGET
) -> list[CapturedView]:
    """``n_views`` views, each captured once the camera is at its viewing pose."""
    if n_views < 1:
        raise RehabError(f"views: expected >= 1, got {n_views}")
    out = []
    for i in range(n_views):
        camera.move_to_view(i, n_views, what)
        out.append(camera.capture())
        say(f"view {i + 1}: captured")
    return out


def calibrate_from_views(
    views: list[CapturedView], board: BoardSpec, say: Say = _silent
) -> HandEye:
    """Hand-eye calibration from board views (views without the board are skipped, said)."""
    if not views:
        raise RehabError("hand-eye calibration: no views captured")
    intrinsics = views[0].intrinsics
    for i, v in enumerate(views):
        _same_camera(v, intrinsics, i, "the first view was")
    flanges, cams = [], []
    for i, v in enumerate(views):
        try:
            cams.append(board_pose(v.frame.color, board, intrinsics))
            flanges.append(v.T_base_flange)
        except Exception as exc:  # noqa: BLE001 - a RehabError naming the corners found
            say(f"view {i + 1}: skipped ({exc})")
    return calibrate_hand_eye(flanges, cams, intrinsics)


def _same_camera(view: CapturedView, intrinsics: Intrinsics, i: int, against: str) -> None:
    a, b = view.intrinsics, intrinsics
    if (a.width, a.height) != (b.width, b.height):
        raise RehabError(
            f"view {i + 1}: the camera streams {a.width}x{a.height}, {against} {b.width}x{b.height}"
        )


def register_from_views(
    views: list[CapturedView], hand_eye: HandEye, arm: str, *, origin: str = "keypoints"
) -> CameraRegistration:
    """Measure every view and fuse them (rejections listed in the result; ``origin``: see
    :func:`~rehablfd.registration.fusion.fuse_views`). :class:`~rehablfd.errors.RehabError` if a
    view's image size is not the hand-eye calibration's, or if no view is usable."""
    for i, v in enumerate(views):
        _same_camera(v, hand_eye.intrinsics, i, "the hand-eye calibration is for")
    measured: list[ViewMeasurement] = []
    used, ids, rejected = [], [], []
    detector = StillImagePose()
    try:
        for i, v in enumerate(views):
            try:
                measured.append(measure_view(v.frame, hand_eye.intrinsics, arm, detector))
                used.append(v.T_base_flange)
                ids.append(i)
            except ViewRejected as exc:
                rejected.append(f"view {i}: {exc}")
    finally:
        detector.close()
    return fuse_views(
        measured,
        used,
        hand_eye.T_flange_wrist_cam,
        arm,
        rejected,
        view_ids=ids,
        intrinsics=hand_eye.intrinsics,
        origin=origin,
    )


def capture_two_postures(
    camera: WristCamera, n_views: int, say: Say = _silent
) -> tuple[list[CapturedView], list[CapturedView]]:
    """The clinic's two-step capture: ``n_views`` views with the patient in the standard posture
    (:data:`STANDARD_POSTURE`), then ``n_views`` in the exercise's start posture; returns
    ``(standard, at_start)`` for :func:`register_two_postures`."""
    say(f"step 1/2: ask the patient to hold the standard posture ({STANDARD_POSTURE})")
    standard = capture_views(camera, n_views, say, VIEW_TARGET)
    say("step 2/2: ask the patient to take the exercise's start posture and hold it")
    at_start = capture_views(camera, n_views, say, VIEW_TARGET)
    return standard, at_start


def register_two_postures(
    standard: list[CapturedView],
    at_start: list[CapturedView],
    hand_eye: HandEye,
    arm: str,
    *,
    origin: str = "keypoints",
) -> CameraRegistration:
    """The limb length from the standard posture's views, the body frame and the handle the robot
    will hold from the start posture's."""
    return with_limb_from(
        register_from_views(at_start, hand_eye, arm, origin=origin),
        register_from_views(standard, hand_eye, arm),
    )
