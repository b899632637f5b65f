"""The force at rest on a robot: zeroing with the patient relaxed, and the drift check between
repetitions (:mod:`rehablfd.backends.ur5e.drift` judges; this module reads and acts)."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from rehablfd.backends.base import Backend
from rehablfd.backends.ur5e.drift import DriftConfig, DriftMonitor, RestAssessment, assess_rest
from rehablfd.errors import HardwareError
from rehablfd.session.dialogue import Dialogue

Array = NDArray[np.float64]

REST_SAMPLES = 200  # 0.4 s at 500 Hz
REST_ATTEMPTS = 3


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


def relaxed_zero(backend: Backend, dialogue: Dialogue, drift: DriftConfig) -> RestAssessment:
    """With the patient attached and relaxed: report the resting load, zero, check it is ~0.

    Raises:
        HardwareError: the patient does not come to rest in :data:`REST_ATTEMPTS` windows, or
            the force is not ~0 right after zeroing (sensor problem).
    """
    for _ in range(REST_ATTEMPTS):
        a = assess_rest(rest_forces(backend), drift)
        if a.advice != "not_at_rest":
            break
        dialogue.say(f"  {a.message}")
    else:
        raise HardwareError("the patient's arm did not come to rest: not starting")
    dialogue.say(f"  resting load on the handle {a.offset:.1f} N; zeroing with the arm relaxed")
    backend.zero_ft_sensor()
    check = assess_rest(rest_forces(backend), drift)
    if check.advice in ("fault", "rezero"):
        raise HardwareError(f"after zeroing: {check.message}")
    return check


class DriftCheck:
    """Before every repetition after the first: the force at rest against the zero, re-zeroing
    when it has drifted, stopping (HardwareError) when the sensor is at fault."""

    def __init__(self, backend: Backend, dialogue: Dialogue, deadband: float) -> None:
        self.backend = backend
        self.dialogue = dialogue
        self.monitor = DriftMonitor(DriftConfig(deadband=deadband)).zeroed(float(backend.read().stamp))

    def __call__(self, repetition: int) -> None:
        if repetition == 0:
            return
        b = self.backend
        a = assess_rest(rest_forces(b), self.monitor.config)
        self.monitor = self.monitor.update(float(b.read().stamp), a)
        self.dialogue.say(f"  before repetition {repetition + 1}: {a.message}")
        if a.advice == "fault" or self.monitor.advice() == "fault":
            raise HardwareError(f"F/T drift: {a.message}")
        if a.advice == "rezero" or self.monitor.advice() == "rezero":
            b.zero_ft_sensor()
            self.monitor = self.monitor.zeroed(float(b.read().stamp))
            self.dialogue.say("  re-zeroed with the arm relaxed")
