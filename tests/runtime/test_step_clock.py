"""The step clock: a control loop slower than its nominal period integrates the robot's time,
so that the arm (which moves for the real time between commands) stays on its reference."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rehablfd.backends.ideal import IdealKinematicBackend
from rehablfd.control.modes import passive
from rehablfd.control.params import ControllerParams
from rehablfd.geometry import frames
from rehablfd.geometry import quaternion as quat
from rehablfd.learning.dmp import CartesianDMP
from rehablfd.learning.synthetic import demonstration
from rehablfd.runtime import (
    MAX_STEP_PERIODS,
    MIN_STEP_PERIODS,
    SessionSetup,
    StepClock,
    run_session,
)

PERIOD = 0.002
TRACK_ATOL_M = 2e-3  # an ideal robot on a slow loop must still follow the reference to 2 mm


class SlowLoopBackend(IdealKinematicBackend):
    """An ideal robot whose loop takes ``slowdown`` periods of robot time per step (a Python loop
    on a loaded machine): it moves, and its clock advances, for that long."""

    def __init__(self, *args, slowdown: float, **kw) -> None:
        super().__init__(*args, **kw)
        self.slowdown = slowdown

    def wait_period(self) -> None:
        dt = self.period * self.slowdown
        self._p = self._p + self._twist[:3] * dt
        self._q = quat.normalize(quat.multiply(quat.from_rotvec(self._twist[3:] * dt), self._q))
        self._t += dt


def _session(slowdown: float):
    demo = demonstration("elbow_flexion", n_samples=400, duration=4.0, limb_length=0.61)
    path = CartesianDMP.fit(demo, 0.61).reference_path(0.55)
    T = frames.from_pose([0.45, -0.2, 0.3], quat.from_rotvec([0.0, 0.0, np.deg2rad(120.0)]))
    start = path.sample(path.s_start)
    backend = SlowLoopBackend(
        frames.apply(T, start.position),
        quat.multiply(quat.from_matrix(T[:3, :3]), start.quaternion),
        slowdown=slowdown,
    )
    setup = SessionSetup(
        path=path,
        corridor=None,
        params=ControllerParams(mode=passive(1.0), tau=4.0),
        T_base_body=T,
        max_duration_s=30.0,
    )
    return run_session(backend, setup)


def test_a_loop_at_two_thirds_of_500_hz_stays_on_the_path():
    """Before the step clock, the phase advanced 2 ms a step while the arm moved 3 ms: the arm ran
    1.5x ahead of its reference and left the tunnel (measured with the emulator: 7.5 cm)."""
    result = _session(1.5)
    assert result.outcome == "completed", result.halt_reason
    err = (
        np.linalg.norm(result.log["p"] - result.log["p_ref"], axis=1) if "p" in result.log else None
    )
    if err is None:
        pos = np.stack([result.log[k] for k in ("x", "y", "z")], axis=1)
        ref = np.stack([result.log[k] for k in ("x_ref", "y_ref", "z_ref")], axis=1)
        err = np.linalg.norm(pos - ref, axis=1)
    assert float(np.max(err)) < TRACK_ATOL_M


def test_a_punctual_loop_is_bit_identical_to_fixed_steps():
    clock = StepClock(10.0, PERIOD)
    stamps = 10.0 + PERIOD * np.arange(1, 2000)  # accumulated float error of a simulation clock
    assert all(clock.dt(s) == PERIOD for s in [10.0, *stamps])


def test_a_frozen_stamp_still_advances_the_clock_and_is_owed_back():
    clock = StepClock(0.0, PERIOD)
    assert clock.dt(0.0) == PERIOD
    assert [clock.dt(0.0) for _ in range(3)] == [
        PERIOD
    ] * 3  # no new data: stale after 10 ms as before
    assert clock.dt(0.010) == pytest.approx(2 * PERIOD)  # a 10 ms advance less the 6 ms credited
    assert clock.dt(float("nan")) == PERIOD


@settings(max_examples=200, deadline=None)
@given(st.lists(st.floats(0.0, 0.012), min_size=1, max_size=200))
def test_the_steps_add_up_to_the_robot_time(gaps):
    """Property: every dt is within the clip, and the sum of dts never falls behind the stamps'
    advance and never runs ahead of it by more than what is owed plus the clipped time."""
    clock = StepClock(0.0, PERIOD)
    t, total, lost = 0.0, 0.0, 0.0
    clock.dt(0.0)
    for g in gaps:
        t += g
        target = t - total
        dt = clock.dt(t)
        assert MIN_STEP_PERIODS * PERIOD - 1e-15 <= dt <= MAX_STEP_PERIODS * PERIOD + 1e-15
        lost += max(0.0, target - MAX_STEP_PERIODS * PERIOD) if g > 0 else 0.0
        total += dt
    assert total + lost >= t - 0.01 * PERIOD * len(gaps) - 1e-12
    assert total - t <= clock.owed + 0.01 * PERIOD * len(gaps) + 1e-12
