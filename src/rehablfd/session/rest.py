"""The force at rest on a robot: zeroing with the patient relaxed, and the drift check between
repetitions (:mod:`rehablfd.backends.ur5e.drift` judges; this module moves, reads and acts).

The relaxed arm's load on the handle depends on its posture, so a rest window tells sensor drift
from posture only in the pose where the sensor was zeroed. Before every repetition after the
first, :class:`DriftCheck` therefore brings the handle back to the path's start (the pose of the
zeroing: :func:`rehablfd.session.plan.path_from_handle` starts the path there) with the step's
own approach, every halt check on, to within :data:`REST_TOL_M`, stops, and compares the force
at rest with the one measured right after zeroing (docs/robot.md, "The rest check between
repetitions").
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
from numpy.typing import NDArray

from rehablfd.backends.base import Backend
from rehablfd.backends.ur5e.drift import DriftConfig, DriftMonitor, RestAssessment, assess_rest
from rehablfd.errors import HardwareError
from rehablfd.runtime import (
    LogSink,
    Outcome,
    SessionResult,
    SessionSetup,
    StepHook,
    StopPoll,
    run_session,
)
from rehablfd.session.dialogue import Dialogue

Array = NDArray[np.float64]

REST_SAMPLES = 200  # 0.4 s at 500 Hz
REST_ATTEMPTS = 3
#: the rest check's pose is within this of the zeroing's [m]: along a straight arm the relaxed
#: arm's load changes steeply with the pose, and this keeps it well under the re-zero line
#: (docs/robot.md, "The rest check between repetitions")
REST_TOL_M = 1e-4


def rest_forces(backend: Backend, n_samples: int = REST_SAMPLES) -> Array:
    """``n_samples`` wrenches (n, 6) read one period apart with the robot still (nothing sent)."""
    rows = np.zeros((n_samples, 6))
    for i in range(n_samples):
        r = backend.read()
        if r.fault:
            raise HardwareError(f"while measuring the force at rest: {r.fault}")
        rows[i] = r.wrench
        backend.wait_period()
    return rows


def at_rest(
    backend: Backend, dialogue: Dialogue, config: DriftConfig, reference: Array | None = None
) -> RestAssessment:
    """A rest window judged against ``reference`` (:func:`assess_rest`), measured again while
    the patient is not at rest, at most :data:`REST_ATTEMPTS` times.

    Raises
    ------
    HardwareError
        The patient's arm does not come to rest.
    """
    for _ in range(REST_ATTEMPTS):
        a = assess_rest(rest_forces(backend), config, reference)
        if a.advice != "not_at_rest":
            return a
        dialogue.say(f"  {a.message}")
    raise HardwareError(
        f"the patient's arm did not come to rest in {REST_ATTEMPTS} windows: not moving"
    )


def zero_relaxed(backend: Backend, dialogue: Dialogue, config: DriftConfig) -> RestAssessment:
    """Zero the sensor where the handle is and measure the force at rest right after it: the
    reference of later rest checks in this pose.

    Raises
    ------
    HardwareError
        The patient does not come to rest, or the force is not ~0 right after zeroing (a sensor
        problem).
    """
    backend.zero_ft_sensor()
    check = at_rest(backend, dialogue, config)
    if check.advice in ("fault", "rezero"):
        raise HardwareError(f"after zeroing: {check.message}")
    return check


def relaxed_zero(backend: Backend, dialogue: Dialogue, drift: DriftConfig) -> RestAssessment:
    """With the patient attached and relaxed: report the resting load, zero, check it is ~0.

    Returns
    -------
    RestAssessment
        The window right after zeroing; its ``mean_force`` is the reference of the rest checks.

    Raises
    ------
    HardwareError
        The patient does not come to rest in :data:`REST_ATTEMPTS` windows, or the force is not
        ~0 right after zeroing (sensor problem).
    """
    a = at_rest(backend, dialogue, drift)
    dialogue.say(f"  resting load on the handle {a.offset:.1f} N; zeroing with the arm relaxed")
    return zero_relaxed(backend, dialogue, drift)


class DriftCheck:
    """Before every repetition after the first: back to the pose of the zeroing, the force at
    rest against the one measured there after zeroing; re-zero when it has drifted, stop
    (HardwareError) when the sensor is at fault.

    Parameters
    ----------
    backend : Backend
        The connected robot, its sensor zeroed at the start of ``setup.path``.
    dialogue : Dialogue
        Where the operator reads each check.
    setup : SessionSetup
        The repetitions' set-up: its path starts at the pose of the zeroing.
    zeroed : RestAssessment
        The rest window right after zeroing (:func:`relaxed_zero`).
    sink, hook, should_stop
        As for :func:`rehablfd.runtime.run_session`: the approach is logged, watched and
        stoppable like a repetition.
    """

    def __init__(
        self,
        backend: Backend,
        dialogue: Dialogue,
        setup: SessionSetup,
        zeroed: RestAssessment,
        *,
        sink: LogSink | None = None,
        hook: StepHook | None = None,
        should_stop: StopPoll | None = None,
    ) -> None:
        self.backend = backend
        self.dialogue = dialogue
        self.setup = replace(setup, params=replace(setup.params, start_tol_m=REST_TOL_M))
        self.config = DriftConfig(deadband=setup.params.deadband)
        self.reference = np.asarray(zeroed.mean_force, dtype=float)
        self.sink, self.hook, self.should_stop = sink, hook, should_stop
        self.monitor = DriftMonitor(self.config).zeroed(float(backend.read().stamp))

    def __call__(self, repetition: int) -> SessionResult | None:
        """The approach's result (None before the first repetition). A result that did not
        complete ends the session; a drifted sensor is re-zeroed; a faulty one raises.

        Raises
        ------
        HardwareError
            The offset is above the fault line, or the arm does not come to rest.
        """
        if repetition == 0:
            return None
        b = self.backend
        approach = run_session(
            b,
            self.setup,
            sink=self.sink,
            hook=self.hook,
            should_stop=self.should_stop,
            approach_only=True,
        )
        if approach.outcome != Outcome.COMPLETED:
            return approach
        a = at_rest(b, self.dialogue, self.config, self.reference)
        self.monitor = self.monitor.update(float(b.read().stamp), a)
        self.dialogue.say(f"  before repetition {repetition + 1}, at the start pose: {a.message}")
        if a.advice == "fault" or self.monitor.advice() == "fault":
            raise HardwareError(f"F/T drift: {a.message}")
        if a.advice == "rezero" or self.monitor.advice() == "rezero":
            self.reference = np.asarray(
                zero_relaxed(b, self.dialogue, self.config).mean_force, dtype=float
            )
            self.monitor = self.monitor.zeroed(float(b.read().stamp))
            self.dialogue.say("  re-zeroed with the arm relaxed")
        return approach
