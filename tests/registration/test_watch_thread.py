"""The robot's trunk watch (camera thread + ``trunk_measure.LiveTrunkMeasure``) on simulated wrist-camera
frames: the real per-frame measurement (MediaPipe on the rendered patient, through the calibrated
mount and the TCP pose the loop publishes), fed through a fake camera iterator, with the loop's
steps driven by the test (tests/backends/test_trunk_watch_robot.py runs it beside the 500 Hz loop
over the ur_rtde stand-in)."""

from __future__ import annotations

import queue
import time
from types import SimpleNamespace
from typing import Any

import numpy as np
import pytest

from rehablfd.geometry import frames
from rehablfd.geometry import quaternion as quat
from rehablfd.registration.trunk_watch import TrunkWatch, TrunkWatchConfig
from rehablfd.registration.watch_thread import WatchThread

from .watch_helpers import STILL_SHIFT_MAX_M, STILL_TURN_MAX_DEG, TURN_ATOL_DEG, ListSink

GUARD_S = 60.0  # a hung test's guard only


class QueueCamera:
    def __init__(self) -> None:
        self.q: queue.Queue[Any] = queue.Queue()

    def __iter__(self) -> Any:
        while (item := self.q.get()) is not None:
            yield item

    def close(self) -> None:
        self.q.put(None)


@pytest.fixture(scope="module")
def scene():  # type: ignore[no-untyped-def]
    from rehablfd.sim.cameras.wrist.calibration import SIM_T_FLANGE_WRIST_CAM
    from rehablfd.sim.cameras.wrist.patient import patient_scene
    from rehablfd.sim.cameras.wrist.register import calibrate_sim_hand_eye, viewing_poses
    from rehablfd.sim.cameras.wrist.scene import WristCameraRenderer
    from rehablfd.sim.cameras.wrist.watch import moved_scene, yaw_turn
    from rehablfd.sim.patient import PatientSpec
    from rehablfd.sim.scene import SimConfig
    from rehablfd.sim.world import SimWorld

    w = SimWorld(PatientSpec(limb_length=0.58), SimConfig(visual_meshes=False))
    w.reset()
    he = calibrate_sim_hand_eye(w)
    T_world_cam = viewing_poses(w, 2, 0)[1]  # the frontal registration view
    T_base_flange = (
        frames.invert(np.asarray(w.T_world_base, float))
        @ T_world_cam
        @ frames.invert(SIM_T_FLANGE_WRIST_CAM)
    )
    content = patient_scene(w, markers=False)
    turned = moved_scene(content, yaw_turn(20.0, start_s=0.0, ramp_s=1e-3)(w)(1.0))
    away = moved_scene(
        content, frames.transform(np.eye(3), np.array([0.0, 6.0, 0.0]))
    )  # out of view
    out = {}
    for name, c in (("still", content), ("turned", turned), ("away", away)):
        with WristCameraRenderer(c, he.intrinsics, seed=0) as cam:
            out[name] = cam.render(T_world_cam)
    return w, he, T_base_flange, out


@pytest.mark.slow
def test_rendered_frames_through_the_camera_thread(scene) -> None:  # type: ignore[no-untyped-def]
    from rehablfd.registration.trunk_measure import LiveTrunkMeasure

    w, he, T_base_flange, rendered = scene
    # the reference: the still patient measured once, synchronously, the same way
    m = LiveTrunkMeasure(he, str(w.patient.arm))
    T_ref = m(rendered["still"], T_base_flange)
    m.close()
    assert T_ref is not None
    # a controller TCP 12 cm beyond the flange: the thread must map the loop's TCP pose back
    T_flange_tcp = frames.from_pose([0.0, 0.0, 0.12], [np.cos(0.2), 0.0, 0.0, np.sin(0.2)])
    p, q = frames.to_pose(T_base_flange @ T_flange_tcp)
    sink = ListSink()
    watch = TrunkWatch(
        T_ref, None, TrunkWatchConfig(max_shift_m=0.05, max_turn_deg=10.0, period_s=0.5), sink
    )
    cam = QueueCamera()
    thread = WatchThread(
        watch,
        cam,
        LiveTrunkMeasure(he, str(w.patient.arm)),
        T_flange_tcp=T_flange_tcp,
        on_close=cam.close,
        stall_s=1e9,
    )  # this loop steps faster than real time
    reading = SimpleNamespace(
        tcp_position=np.asarray(p), tcp_quaternion=quat.normalize(np.asarray(q))
    )
    stopped_at: int | None = None
    with thread:
        step = 0
        for name in ("still", "away", "turned"):
            before = len(thread.lags)
            cam.q.put(rendered[name])
            t0 = time.monotonic()
            while len(thread.lags) == before:  # the loop steps on while the thread measures
                step += 1
                thread.hook(reading, SimpleNamespace(state=SimpleNamespace(t=step * 0.002 + 300.0)))
                assert time.monotonic() - t0 < GUARD_S, (
                    "the camera thread did not answer (test guard)"
                )
            if thread.should_stop():
                stopped_at = step
            else:  # let the next sample come due (period_s of loop time)
                for _ in range(260):
                    step += 1
                    thread.hook(
                        reading, SimpleNamespace(state=SimpleNamespace(t=step * 0.002 + 300.0))
                    )
    assert not thread.alive and thread.failure is None
    assert [k for _, k, _ in sink.events] == ["trunk_watch_skipped", "trunk_shift"]
    assert stopped_at == step  # stopped at the step that took the turned frame's verdict
    assert max(thread.lags) <= 1
    (_t1, shift1, turn1), (t3, _, turn3) = watch.samples
    assert shift1 <= STILL_SHIFT_MAX_M and turn1 <= STILL_TURN_MAX_DEG  # the TCP offset was undone
    assert turn3 == pytest.approx(20.0, abs=TURN_ATOL_DEG)
    assert watch.shift is not None and watch.shift.t == t3


def test_live_measure_maps_through_the_mount_and_skips_a_rejected_view() -> None:
    from rehablfd.perception.frames_io import Intrinsics
    from rehablfd.registration import trunk_measure
    from rehablfd.registration.handeye import HandEye
    from rehablfd.registration.skeleton import ViewRejected

    X = frames.from_pose([0.01, 0.02, 0.05], [1.0, 0.0, 0.0, 0.0])
    he = HandEye(X, Intrinsics(64, 48, 50.0, 50.0, 32.0, 24.0), 0.0, 0.0, 3)
    T_cam_body = frames.from_pose([0.0, 0.0, 1.0], [np.cos(0.1), 0.0, 0.0, np.sin(0.1)])
    made: list[str] = []

    class Detector:
        def close(self) -> None:
            made.append("closed")

    answers: list[Any] = [SimpleNamespace(T_cam_body=T_cam_body), ViewRejected("no person in view")]

    def fake_measure_trunk(frame: Any, intrinsics: Any, arm: str, detector: Any) -> Any:
        a = answers.pop(0)
        if isinstance(a, Exception):
            raise a
        return a

    from rehablfd.registration import skeleton

    mp = pytest.MonkeyPatch()
    mp.setattr(skeleton, "measure_trunk", fake_measure_trunk)
    try:
        m = trunk_measure.LiveTrunkMeasure(
            he, "right", make_detector=lambda: made.append("made") or Detector()
        )
        T_bf = frames.from_pose([0.4, -0.1, 0.3], [0.0, 1.0, 0.0, 0.0])
        T = m(object(), T_bf)
        assert m(object(), T_bf) is None and m.last_reason == "no person in view"
        m.close()
    finally:
        mp.undo()
    assert made == ["made", "closed"]  # one detector, made on first use, closed
    expected = T_bf @ X @ T_cam_body
    assert T is not None
    np.testing.assert_allclose(T[:3, 3], expected[:3, 3], atol=1e-12)
    # the registration's gravity-up trunk axes: z the base vertical, x the shoulder line made horizontal
    xh = expected[:3, 0] - expected[2, 0] * np.array([0.0, 0.0, 1.0])
    np.testing.assert_allclose(T[:3, 2], [0.0, 0.0, 1.0], atol=1e-12)
    np.testing.assert_allclose(T[:3, 0], xh / np.linalg.norm(xh), atol=1e-12)
