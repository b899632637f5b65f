"""The trunk watch on the robot: the measurement in a camera thread beside the 500 Hz loop.

A RealSense frame plus MediaPipe takes tens of milliseconds, so the measurement never runs in the
control step. Two threads share three plain slots (no lock is ever taken by the control step)::

    control thread (hook, every step)          camera thread (WatchThread._run)
    ---------------------------------          -------------------------------------------
    publish (t, TCP pose)  ──── _pose ────▶    take the next frame; when the loop's time t has
                                               passed the next sample time (every period_s),
                                               measure T_base_body from the frame and the pose
    drain the results      ◀── _results ───    append (t, T_base_body or None)
    TrunkWatch.report(...) → trunk_shift / trunk_watch_skipped events (the session log is
    written by the control thread only: the SQLite writer is not shared across threads)
    should_stop()  →  the runtime stops the robot (outcome ``aborted``)

The sampling is paced by the **loop's** time (the robot's clock published by the hook), not by a
wall clock; frames in between are taken from the camera and dropped (the newest frame is
measured). A result reaches the loop at its next step: the hook drains the queue every step and
``should_stop`` is polled right after the hook in the same step (:attr:`WatchThread.lags` counts,
per result, the control steps between the camera thread posting it and the loop using it).

A sample without a usable view (the wrist camera follows the TCP; the trunk is often out of view)
is a ``trunk_watch_skipped`` event and never stops the exercise.

**When the watch itself fails** — the camera thread raises (camera unplugged: LiveRealSense raises
after 2 s without a frame; MediaPipe error), its frame stream ends, or it posts nothing for
``stall_s`` of loop time (stuck) — the control step is not delayed (it only reads flags), the
failure is written as a ``trunk_watch_failed`` event and **the exercise is stopped** (outcome
``aborted``), as for a trunk shift. Why a stop and not "continue as without watch": the operator
chose the watch for this session (a patient who may slide or turn); a watch that is silently gone
leaves the exercise placed by a registration that nobody checks any more, which is the hazard the
watch was asked to cover. Stopping a rehabilitation exercise is the robot's safe state (a
controlled ``speedStop``, the wrist held, nothing pulled); the cost is a repetition to repeat,
without ``--trunk-watch`` if the camera cannot be fixed (the operator's explicit choice then).

The thread is started by ``with WatchThread(...)`` and stopped and joined on leaving the block
(every exit path: completed, halted, aborted, exception, Ctrl-C); a camera blocked in a frame wait
is unblocked by ``on_close`` (LiveRealSense.close) before the second join. It is a daemon thread,
so even a thread that never returns cannot keep the process alive.

Shared interpreter: the camera thread shares the GIL with the control loop. MediaPipe and the
RealSense pipeline run in C++ (pyrealsense2 and MediaPipe release the GIL for the heavy parts),
but Python code in the camera thread can hold the GIL for up to ``sys.getswitchinterval()``
(5 ms by default, 2.5 periods); while the watch runs the interval is lowered to
:data:`SWITCH_INTERVAL_S` and restored afterwards. The session's ``overruns`` count shows what
remains; a separate process would remove it (not built, docs/registration.md).
"""

from __future__ import annotations

import sys
import threading
from collections import deque
from collections.abc import Callable, Iterable
from typing import Any, Protocol, Self

import numpy as np
from numpy.typing import NDArray

from rehablfd.geometry import frames
from rehablfd.registration.trunk_watch import TrunkWatch

Array = NDArray[np.float64]

#: the GIL switch interval while the camera thread runs [s] (Python's default is 0.005)
SWITCH_INTERVAL_S = 0.0005
#: a jump in loop time larger than this means the loop was not running (between repetitions) [s]
LOOP_GAP_S = 0.1
#: how long closing waits for the camera thread before and after ``on_close`` [s]
JOIN_TIMEOUT_S = 3.0


class FrameMeasure(Protocol):
    """``(frame, T_base_flange) -> T_base_body`` or None (no usable view); ``close()`` after use;
    an optional ``prepare()`` is called when the thread starts.

    Called in the camera thread only (MediaPipe's detector is made and closed there)."""

    def __call__(self, frame: Any, T_base_flange: Array) -> Array | None: ...

    def close(self) -> None: ...


def default_stall_s(period_s: float) -> float:
    """No result for this long [s] of loop time is a stalled watch: three periods plus the
    RealSense's own 2 s frame timeout plus a second of measurement."""
    return 3.0 * period_s + 3.0


class WatchThread:
    """A :class:`TrunkWatch` fed by a camera thread (module docstring).

    Args:
        watch: the latch and its limits (``watch.config.period_s`` paces the samples); its
            ``sink`` (the session log) is written from the control thread only.
        camera: an iterable of frames (``LiveRealSense``); iterated in the camera thread only.
        measure: the per-frame measurement (:class:`rehablfd.registration.trunk_measure.LiveTrunkMeasure`).
        T_flange_tcp: the controller's TCP in the flange frame (the loop reads TCP poses).
        stall_s: loop time [s] without any result (measured or skipped) that counts as a failure.
        on_close: called when the thread does not end after the stop request (closes the camera
            to unblock a frame wait).
    """

    def __init__(
        self,
        watch: TrunkWatch,
        camera: Iterable[Any],
        measure: FrameMeasure,
        *,
        T_flange_tcp: Array | None = None,
        stall_s: float | None = None,
        on_close: Callable[[], None] | None = None,
    ) -> None:
        self.watch = watch
        self._camera = camera
        self._measure = measure
        self._T_tcp_flange = frames.invert(
            np.eye(4) if T_flange_tcp is None else np.asarray(T_flange_tcp, float)
        )
        self.stall_s = (
            float(stall_s) if stall_s is not None else default_stall_s(watch.config.period_s)
        )
        self._on_close = on_close
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        # slots shared with the camera thread (single assignments / deque appends: no lock)
        self._pose: tuple[float, Array, Array] | None = None
        self._results: deque[tuple[float, Array | None, int]] = deque()
        self._thread_error: str | None = None
        self._thread_done = False
        # control-thread state
        self.steps = 0
        self.lags: list[int] = []
        self.measured = 0
        self.failure: str | None = None
        self._last_t: float | None = None
        self._since: float = 0.0
        self._old_switch: float | None = None

    # ---------------------------------------------------------------- life cycle
    @property
    def sink(self) -> Any:
        return self.watch.sink

    @sink.setter
    def sink(self, value: Any) -> None:
        self.watch.sink = value

    def start(self) -> None:
        if self._thread is not None:
            return
        self._old_switch = sys.getswitchinterval()
        sys.setswitchinterval(min(self._old_switch, SWITCH_INTERVAL_S))
        self._thread = threading.Thread(target=self._run, name="trunk-watch-camera", daemon=True)
        self._thread.start()

    def close(self) -> bool:
        """Stop and join the camera thread; True when it ended (False: left running, a daemon)."""
        ended = True
        if self._thread is not None:
            self._stop.set()
            self._thread.join(JOIN_TIMEOUT_S)
            if self._thread.is_alive() and self._on_close is not None:
                try:
                    self._on_close()
                except Exception:  # noqa: BLE001 - closing must go on
                    pass
                self._thread.join(JOIN_TIMEOUT_S)
            ended = not self._thread.is_alive()
        if self._old_switch is not None:
            sys.setswitchinterval(self._old_switch)
            self._old_switch = None
        return ended

    @property
    def alive(self) -> bool:
        return self._thread is not None and self._thread.is_alive()

    def __enter__(self) -> Self:
        self.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # ---------------------------------------------------------------- camera thread
    def _run(self) -> None:
        next_t = -np.inf
        period = self.watch.config.period_s
        try:
            prepare = getattr(self._measure, "prepare", None)
            if prepare is not None:
                prepare()  # the detector's model loads now, while the operator prepares, not mid-exercise
            frames_it = iter(self._camera)
            while not self._stop.is_set():
                try:
                    frame = next(frames_it)
                except StopIteration:
                    if not self._stop.is_set():
                        self._thread_error = "the camera's frame stream ended"
                    return
                pose = self._pose
                if self._stop.is_set() or pose is None or pose[0] < next_t:
                    continue  # the loop is not running yet, or not time for a sample: drop the frame
                t, p, q = pose
                next_t = t + period
                T_base_flange = frames.from_pose(p, q) @ self._T_tcp_flange
                T = self._measure(frame, T_base_flange)
                self._results.append((t, None if T is None else np.asarray(T, float), self.steps))
        except BaseException as exc:  # noqa: BLE001 - reported to the loop as a failure
            self._thread_error = f"{type(exc).__name__}: {exc}"
        finally:
            try:
                self._measure.close()
            except Exception:  # noqa: BLE001 - the first failure is the one reported
                pass
            self._thread_done = True

    # ---------------------------------------------------------------- control thread
    def hook(self, reading: Any, result: Any) -> None:
        """A :class:`rehablfd.runtime.StepHook`: publish the pose, take the results, check the
        camera thread. Never blocks (no lock, no wait, no I/O except the log's events)."""
        t = float(result.state.t)
        self.steps += 1
        self._pose = (t, reading.tcp_position, reading.tcp_quaternion)
        if self._last_t is None or t - self._last_t > LOOP_GAP_S:
            self._since = t  # the loop (re)started: the stall clock starts now
        self._last_t = t
        while self._results:
            t_frame, T, posted_at = self._results.popleft()
            self.lags.append(self.steps - posted_at)
            self.measured += T is not None
            self._since = t
            self.watch.report(t_frame, T)
        if self.failure is None and not self.watch.should_stop():
            if self._thread_done and not self._stop.is_set():
                self._fail(t, self._thread_error or "the camera thread ended")
            elif self._thread is None:
                self._fail(t, "the camera thread was not started")
            elif t - self._since > self.stall_s:
                self._fail(
                    t, f"no measurement for {self.stall_s:g} s (camera or measurement stalled)"
                )

    def _fail(self, t: float, why: str) -> None:
        self.failure = why
        sink = self.watch.sink
        if sink is not None:
            sink.event(
                t,
                "trunk_watch_failed",
                f"trunk watch failed ({why}): exercise stopped; fix the camera or run without --trunk-watch",
            )

    def should_stop(self) -> str:
        """Why the exercise must stop, once the watch has failed or a trunk shift is latched, else ""
        (a :data:`rehablfd.runtime.StopPoll`)."""
        if self.failure is not None:
            return f"trunk watch failed: {self.failure}"
        return self.watch.should_stop()
