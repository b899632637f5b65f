"""The trunk watch on the robot's path (``rehab run --robot ur5e --trunk-watch``): a camera thread
beside the 500 Hz loop, over the ur_rtde STAND-IN, with a scripted frame queue and a stand-in
measurement (tests/registration/test_watch_thread.py feeds rendered frames through the real one).

Time is the fake controller's clock; the frame queue is fed from inside ``waitPeriod`` (the
controller's ``on_wait``) and the test waits there until the camera thread has posted its result,
so the control step at which each result was posted is known and the assertions are on steps and
events, never on wall-clock time.
"""

from __future__ import annotations

import queue
import threading
import time
from typing import Any

import numpy as np
import pytest
from fake_rtde import FakeUrController
from run_files import PATIENT, write_run_files

from rehablfd.backends.ur5e.config import UrConfig
from rehablfd.backends.ur5e.rtde import UrRtdeBackend
from rehablfd.cli import cmd_run
from rehablfd.cli.main import main
from rehablfd.errors import HardwareError
from rehablfd.geometry import frames
from rehablfd.perception.frames_io import Intrinsics
from rehablfd.registration import watch_thread as wt
from rehablfd.registration.handeye import HandEye, save_hand_eye
from rehablfd.registration.trunk_watch import TrunkWatch, TrunkWatchConfig
from rehablfd.registration.watch_thread import WatchThread
from rehablfd.session.run import RunOptions, run_robot_session
from rehablfd.store import SessionStore

HOST = "192.0.2.20"  # TEST-NET-1, never contacted
T_REF = np.eye(4)
#: a guard against a hung test only (the assertions never use it)
GUARD_S = 20.0
PERIOD_S = 0.2  # 100 control steps at 500 Hz


@pytest.fixture(autouse=True)
def _short_join(
    monkeypatch,
):  # a scripted camera sends no frame after the last one: do not wait 3 s
    monkeypatch.setattr(wt, "JOIN_TIMEOUT_S", 0.05)


def _moved(shift_m: float) -> np.ndarray:
    return frames.transform(np.eye(3), np.array([shift_m, 0.0, 0.0]))


class ListSink:
    def __init__(self) -> None:
        self.events: list[tuple[float, str, str]] = []
        self.rows = 0

    def append(self, row: list[float]) -> None:
        self.rows += 1

    def event(self, t: float, kind: str, detail: str = "") -> None:
        self.events.append((t, kind, detail))

    def flush(self) -> None:
        pass

    def first(self, kind: str) -> tuple[float, str, str]:
        return next(e for e in self.events if e[1] == kind)

    def kinds(self) -> list[str]:
        return [k for _, k, _ in self.events if k.startswith("trunk")]


class ScriptedCamera:
    """A camera whose frames are what the test puts in; an exception put in is raised; closing it
    ends the stream (as LiveRealSense.close ends a blocked frame wait)."""

    def __init__(self) -> None:
        self.q: queue.Queue[Any] = queue.Queue()
        self.closed = False

    def __iter__(self) -> Any:
        while True:
            item = self.q.get()
            if item is StopIteration:
                return
            if isinstance(item, BaseException):
                raise item
            yield item

    def close(self) -> None:
        self.closed = True
        self.q.put(StopIteration)


class ScriptedMeasure:
    """The frame *is* the measurement (T_base_body or None); records the thread it ran in."""

    def __init__(self) -> None:
        self.threads: set[str] = set()
        self.closed_in: str | None = None
        self.flanges: list[np.ndarray] = []

    def __call__(self, frame: Any, T_base_flange: np.ndarray) -> np.ndarray | None:
        self.threads.add(threading.current_thread().name)
        self.flanges.append(T_base_flange)
        return frame

    def close(self) -> None:
        self.closed_in = threading.current_thread().name


def _wait(cond: Any) -> None:
    t0 = time.monotonic()
    while not cond():
        if time.monotonic() - t0 > GUARD_S:
            raise AssertionError("the camera thread did not answer (test guard)")
        time.sleep(0.001)


@pytest.fixture(scope="module")
def exercise_files(tmp_path_factory):
    d = tmp_path_factory.mktemp("watch")
    f = write_run_files(d)
    he_path = d / "he.json"
    save_hand_eye(
        he_path,
        HandEye(np.eye(4), Intrinsics(640, 480, 600.0, 600.0, 320.0, 240.0), 0.001, 0.1, 10),
    )
    return f.exercise, f.calibration, f.registration, he_path, f.T_base_body


def _backend(c: FakeUrController) -> Any:
    def make(factor: float, prep: Any) -> Any:
        cfg = UrConfig(host=HOST, stop_settle_s=0.02)
        return UrRtdeBackend(
            cfg.scaled(factor) if factor < 1 else cfg,
            c.control_factory,
            c.receive_factory,
            clock=c.clock,
            sleep=c.sleep,
        ), None

    return make


def _run(files: Any, c: FakeUrController, thread: WatchThread, sink: ListSink) -> Any:
    ex, cal, reg, _, _ = files
    opt = RunOptions(
        exercise=ex,
        patient_id=PATIENT,
        calibration=cal,
        registration=reg,
        alpha=1.0,
        max_duration_s=20.0,
        assume_yes=True,
    )

    def open_sink(params: Any) -> ListSink:
        thread.sink = sink
        return sink

    with thread:
        results = run_robot_session(
            opt,
            _backend(c),
            say=lambda _: None,
            first_run=False,
            open_sink=open_sink,
            hook=thread.hook,
            should_stop=thread.should_stop,
        )
    return results


class Script:
    """``on_wait``: at the given control steps put a frame in and wait until it was measured."""

    def __init__(self, thread: WatchThread, camera: ScriptedCamera, at: dict[int, Any]) -> None:
        self.thread, self.camera, self.at = thread, camera, at
        self.posted_at: dict[int, int] = {}
        self.poses: dict[int, Any] = {}

    def __call__(self, ctrl: FakeUrController) -> None:
        step = self.thread.steps
        if step in self.at and step not in self.posted_at:
            before = self.thread.lags.__len__() + len(self.thread._results)
            self.camera.q.put(self.at[step])
            _wait(lambda: len(self.thread.lags) + len(self.thread._results) > before)
            self.posted_at[step] = step
            self.poses[step] = (
                self.thread._pose
            )  # this step's pose: the one the thread measured with


def _watch(files: Any, **kw: Any) -> tuple[WatchThread, ScriptedCamera, ScriptedMeasure]:
    cam, meas = ScriptedCamera(), ScriptedMeasure()
    watch = TrunkWatch(
        files[4], None, TrunkWatchConfig(max_shift_m=0.05, max_turn_deg=10.0, period_s=PERIOD_S)
    )
    return WatchThread(watch, cam, meas, on_close=cam.close, **kw), cam, meas


def test_a_shift_stops_the_robot_in_the_step_after_it_was_measured(exercise_files) -> None:
    T_ref = exercise_files[4]
    thread, cam, meas = _watch(exercise_files)
    c = FakeUrController()
    script = Script(thread, cam, {50: T_ref, 200: None, 350: T_ref @ _moved(0.08)})
    c.on_wait = script
    sink = ListSink()
    (result,) = _run(exercise_files, c, thread, sink)
    assert result.outcome == "aborted"
    assert sink.kinds() == ["trunk_watch_skipped", "trunk_shift"]
    assert "trunk moved 8.0 cm" in sink.first("trunk_shift")[2]
    assert (
        result.halt_reason == sink.first("trunk_shift")[2]
    )  # the outcome says why, not "the operator"
    # every result reached the loop at the step it was posted or the next one, and the robot was
    # stopped in the step that took the shift: the hook drains, should_stop is polled after it
    assert thread.lags and max(thread.lags) <= 1
    assert result.steps in (351, 352)
    assert "speedStop" in c.names()
    # the measurement ran in the camera thread, with the loop's TCP pose of that step as the
    # flange (no --tcp: the controller's TCP is the flange)
    assert meas.threads == {"trunk-watch-camera"} and meas.closed_in == "trunk-watch-camera"
    assert len(meas.flanges) == 3
    for got, (_, p, q) in zip(meas.flanges, script.poses.values(), strict=True):
        np.testing.assert_allclose(got, frames.from_pose(p, q), atol=1e-12)
    assert not thread.alive and thread.failure is None


def test_views_without_the_trunk_are_skipped_and_the_exercise_completes(exercise_files) -> None:
    thread, cam, _ = _watch(exercise_files)
    c = FakeUrController()
    script = Script(thread, cam, {k: None for k in range(10, 20000, 150)})
    c.on_wait = script
    sink = ListSink()
    (result,) = _run(exercise_files, c, thread, sink)
    assert result.outcome == "completed", sink.events
    n = len(script.posted_at)
    assert n >= 5 and sink.kinds() == ["trunk_watch_skipped"] * n and thread.watch.skipped == n
    # joined on the way out: blocked in its frame wait (no more frames come), unblocked by on_close
    assert not thread.alive and cam.closed


def test_a_camera_thread_that_raises_stops_the_exercise_with_an_event(exercise_files) -> None:
    thread, cam, meas = _watch(exercise_files)
    c = FakeUrController()
    state: dict[str, int] = {}

    def on_wait(ctrl: FakeUrController) -> None:
        if thread.steps == 120 and "raised" not in state:
            cam.q.put(HardwareError("realsense://: frame 37: no frames (timeout)"))
            _wait(lambda: not thread.alive)
            state["raised"] = thread.steps

    c.on_wait = on_wait
    sink = ListSink()
    (result,) = _run(exercise_files, c, thread, sink)
    assert result.outcome == "aborted"
    assert sink.kinds() == ["trunk_watch_failed"]
    assert (
        "HardwareError" in sink.first("trunk_watch_failed")[2]
        and "no frames" in sink.first("trunk_watch_failed")[2]
    )
    assert result.halt_reason.startswith("trunk watch failed: HardwareError")
    assert result.steps == state["raised"] + 1  # the very next step saw it and stopped
    assert meas.closed_in == "trunk-watch-camera"


def test_a_stalled_camera_stops_the_exercise_after_stall_s_of_loop_time(exercise_files) -> None:
    thread, cam, _ = _watch(exercise_files, stall_s=0.5)
    c = FakeUrController()  # nothing is ever put in the frame queue: the thread waits forever
    sink = ListSink()
    (result,) = _run(exercise_files, c, thread, sink)
    assert result.outcome == "aborted" and sink.kinds() == ["trunk_watch_failed"]
    assert "stalled" in sink.first("trunk_watch_failed")[2]
    t_fail = sink.first("trunk_watch_failed")[0]
    t0 = float(result.log["t"][0])
    assert 0.5 < t_fail - t0 <= 0.5 + 2 * 0.002
    # the thread was blocked in its frame wait: closing unblocked it (on_close) and joined it
    assert cam.closed and not thread.alive


def test_the_thread_is_joined_when_the_session_ends_in_an_exception(exercise_files) -> None:
    thread, _cam, _ = _watch(exercise_files)
    c = FakeUrController()

    def interrupt(ctrl: FakeUrController) -> None:
        if thread.steps == 30:
            raise KeyboardInterrupt

    c.on_wait = interrupt
    with pytest.raises(KeyboardInterrupt):
        _run(exercise_files, c, thread, ListSink())
    assert not thread.alive and "speedStop" in c.names()


def test_cli_trunk_watch_refusals(exercise_files, tmp_path, capsys) -> None:
    ex, cal, reg, he, _ = exercise_files
    base = [
        "run",
        str(ex),
        "--patient",
        PATIENT,
        "--calibration",
        str(cal),
        "--db",
        str(tmp_path / "db"),
    ]
    ur = ["--robot", "ur5e", "--host", HOST, "--handle-mass", "0.5", "--registration", str(reg)]
    assert main([*base, *ur, "--trunk-watch"]) != 0
    assert "--hand-eye" in capsys.readouterr().err
    assert (
        main(
            [
                *base,
                "--robot",
                "sim",
                "--registration",
                str(reg),
                "--trunk-watch",
                "--hand-eye",
                str(he),
            ]
        )
        != 0
    )
    assert "--robot ur5e" in capsys.readouterr().err
    assert main([*base, *ur, "--hand-eye", str(he)]) != 0
    assert "only with --trunk-watch" in capsys.readouterr().err
    assert not (tmp_path / "db").exists()  # refused before the session store was opened


def test_cli_trunk_watch_pauses_a_recorded_session(
    exercise_files, tmp_path, monkeypatch, capsys
) -> None:
    ex, cal, reg, he, T_ref = exercise_files
    c = FakeUrController()

    def fake_backend(args: Any, factor: float) -> Any:
        cfg = UrConfig(host=args.host, stop_settle_s=0.02, handle_mass_kg=args.handle_mass)
        return UrRtdeBackend(
            cfg.scaled(factor) if factor < 1 else cfg,
            c.control_factory,
            c.receive_factory,
            clock=c.clock,
            sleep=c.sleep,
        )

    cam = ScriptedCamera()
    opened: list[Any] = []
    threads: list[WatchThread] = []
    real_init = WatchThread.__init__

    def spy_init(self: WatchThread, *a: Any, **kw: Any) -> None:
        real_init(self, *a, **kw)
        threads.append(self)

    def open_camera(serial: Any, intrinsics: Any) -> ScriptedCamera:
        opened.append((serial, intrinsics.width))
        return cam

    from rehablfd.registration import trunk_measure

    monkeypatch.setattr(cmd_run, "_ur5e_backend", fake_backend)
    monkeypatch.setattr(cmd_run, "_open_camera", open_camera)
    monkeypatch.setattr(trunk_measure, "LiveTrunkMeasure", lambda he, arm: ScriptedMeasure())
    monkeypatch.setattr(WatchThread, "__init__", spy_init)

    def on_wait(ctrl: FakeUrController) -> None:
        t = threads[0]
        if t.steps == 300 and not t.lags:
            cam.q.put(T_ref @ frames.transform(np.eye(3), np.array([0.0, 0.03, 0.0])) @ _turn(15.0))
            _wait(lambda: bool(t.lags) or bool(t._results))

    c.on_wait = on_wait
    db = tmp_path / "db.sqlite3"
    rc = main(
        [
            "run",
            str(ex),
            "--robot",
            "ur5e",
            "--host",
            HOST,
            "--patient",
            PATIENT,
            "--calibration",
            str(cal),
            "--registration",
            str(reg),
            "--handle-mass",
            "0.5",
            "--alpha",
            "1.0",
            "--db",
            str(db),
            "--yes",
            "--trunk-watch",
            "--hand-eye",
            str(he),
            "--trunk-max-turn",
            "12",
            "--camera-serial",
            "123",
        ]
    )
    assert rc == 1, capsys.readouterr().err
    assert opened == [("123", 640)] and cam.closed and not threads[0].alive
    with SessionStore.open(db) as store:
        (row,) = store.sessions(PATIENT)
        events = store.events(row.id)
    assert row.outcome == "aborted"
    kinds = [k for _, k, _ in events]
    assert (
        "trunk_shift" in kinds
        and "limits 5 cm, 12 deg" in {k: d for _, k, d in events}["trunk_shift"]
    )


def _turn(deg: float) -> np.ndarray:
    a = np.radians(deg)
    return frames.transform(
        np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1.0]]), np.zeros(3)
    )
