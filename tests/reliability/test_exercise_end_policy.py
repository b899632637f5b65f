"""What ends an exercise that no longer progresses (the supervisor's policy) and the approach to
the start pose: a bounded number of reversals, a stall, never a timeout."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rehablfd.backends.ideal import IdealKinematicBackend
from rehablfd.control.approach import APPROACH_SPEED, START_TOL_M
from rehablfd.control.modes import assisted, passive
from rehablfd.control.params import ControllerParams
from rehablfd.control.supervisor import STALL_KAPPA, repetition_policy
from rehablfd.control.types import Event, EventKind, Mode
from rehablfd.errors import ParameterError
from rehablfd.learning.dmp import CartesianDMP
from rehablfd.learning.synthetic import demonstration
from rehablfd.runtime import SessionSetup, run_session

DT = 0.002
#: an ideal robot follows the reference to 1 mm (tests/runtime/test_runtime.py)
TRACK_ATOL_M = 1e-3


class FlatCorridor:
    """A 0-4 N corridor at every phase."""

    def limits(self, s: float) -> tuple[float, float]:
        return 0.0, 4.0


@pytest.fixture(scope="module")
def path():
    return CartesianDMP.fit(
        demonstration("elbow_flexion", n_samples=200, duration=2.0), 0.61
    ).reference_path(0.61)


def _params(**kw):
    return ControllerParams(mode=passive(1.0), tau=2.0, **kw)


def test_the_last_allowed_reversal_at_one_place_ends_in_a_halt_not_a_resume():
    p = _params(max_reversals=2)
    start = [Event(0.0, EventKind.REVERSAL_START)]
    resume = [Event(0.0, EventKind.REVERSAL_END), Event(0.0, EventKind.RESUME)]
    block, reason = repetition_policy(start, Mode.REVERSING, False, 0.0, 0.60, (0, -1.0, 0), p, DT)
    assert block[:2] == (1, 0.60) and reason == ""
    block, reason = repetition_policy(resume, Mode.FORWARD, False, 1.0, 0.58, block, p, DT)
    assert reason == ""
    block, reason = repetition_policy(start, Mode.REVERSING, False, 0.0, 0.62, block, p, DT)
    assert block[:2] == (2, 0.60) and reason == ""
    _, reason = repetition_policy(resume, Mode.FORWARD, False, 1.0, 0.58, block, p, DT)
    assert reason.startswith("path blocked: 2 reversals at 60 % progress")


def test_reversals_at_different_places_do_not_add_up():
    """A tremor grazing a narrow corridor reverses here and there along the path, not at a block."""
    p = _params(max_reversals=2)
    start = [Event(0.0, EventKind.REVERSAL_START)]
    resume = [Event(0.0, EventKind.REVERSAL_END), Event(0.0, EventKind.RESUME)]
    block = (0, -1.0, 0)
    for progress in (0.2, 0.4, 0.6, 0.8):
        block, reason = repetition_policy(start, Mode.REVERSING, False, 0.0, progress, block, p, DT)
        block, reason = repetition_policy(resume, Mode.FORWARD, False, 1.0, progress, block, p, DT)
        assert block[0] == 1 and reason == ""


def test_a_force_paced_mode_below_the_stall_pace_halts_after_stall_after_s():
    p = ControllerParams(mode=assisted(), tau=2.0, stall_after_s=0.1)
    block, reason = (0, -1.0, 0), ""
    for _ in range(round(0.1 / DT)):
        block, reason = repetition_policy(
            [], Mode.FORWARD, False, 0.5 * STALL_KAPPA, 0.3, block, p, DT
        )
    assert reason.startswith("stalled: pace below")
    block, reason = repetition_policy([], Mode.FORWARD, False, 2 * STALL_KAPPA, 0.3, block, p, DT)
    assert (block[2], reason) == (0, "")
    # the passive pace is not the patient's: a slow α never stalls
    _, reason = repetition_policy(
        [], Mode.FORWARD, False, 0.5 * STALL_KAPPA, 0.3, (0, -1.0, 10**6), _params(), DT
    )
    assert reason == ""


@settings(max_examples=60, deadline=None)
@given(st.lists(st.floats(0.25 * DT, 5 * DT), min_size=1, max_size=400))
def test_the_stall_halts_when_the_steps_dt_add_up_to_stall_after_s(dts):
    """A robot's steps integrate the robot clock's advance (runtime.StepClock, 0.25 to 5 periods):
    the stall is the sum of those, not the number of steps times the last one (through ur_rtde and
    the controller emulator an assisted session halted "stalled ... for 10 s" after 3.8 s)."""
    limit = 0.5 * sum(dts) + 1e-9
    p = ControllerParams(mode=assisted(), tau=2.0, stall_after_s=limit)
    block, stalled_for = (0, -1.0, 0.0), 0.0
    for dt in dts:
        block, reason = repetition_policy(
            [], Mode.FORWARD, False, 0.5 * STALL_KAPPA, 0.3, block, p, dt
        )
        stalled_for += dt
        assert bool(reason) == (stalled_for >= limit - 1e-12), (stalled_for, limit)
        if reason:
            break
    assert block[2] == pytest.approx(stalled_for, abs=1e-12)  # [s]


@pytest.mark.parametrize(
    "bad",
    [
        {"max_reversals": 0},
        {"max_reversals": 2.5},
        {"stall_after_s": 0.0},
        {"stall_after_s": float("nan")},
    ],
)
def test_bad_policy_parameters_are_refused_by_name(bad):
    with pytest.raises(ParameterError, match=next(iter(bad))):
        _params(**bad)


def _session(path, offset, force=None, corridor=None, **kw):
    start = path.sample(path.s_start)
    f = np.zeros(6) if force is None else np.concatenate([force, np.zeros(3)])
    backend = IdealKinematicBackend(
        start.position + np.asarray(offset), start.quaternion, force_script=lambda t, p, q: f
    )
    setup = SessionSetup(path, corridor, _params(**kw), np.eye(4), max_duration_s=30.0)
    with backend:
        return run_session(backend, setup)


def test_an_exercise_starting_off_the_path_first_approaches_the_start(path):
    r = _session(path, (0.02, 0.0, 0.0))
    assert r.outcome == "completed", r.halt_reason
    s = np.asarray(r.log["s"])
    dev = np.asarray(r.log["tunnel_dev"])
    moving = np.flatnonzero(s < path.s_start)[0]  # the phase is held until the approach is over
    assert dev[moving] <= START_TOL_M < dev[moving - 1]  # the step that found it there moved on
    assert moving * DT >= 0.02 / APPROACH_SPEED - 1e-9  # no faster than the approach's speed cap
    speed = np.linalg.norm(
        np.column_stack([r.log["vx"], r.log["vy"], r.log["vz"]])[:moving], axis=1
    )
    assert speed.max() <= APPROACH_SPEED + 1e-12
    # then on the path: the approach's tolerance plus the law's own tracking of an ideal robot
    assert float(np.nanmax(dev[moving:])) < START_TOL_M + TRACK_ATOL_M


def test_an_offset_outside_the_tunnel_halts_instead_of_approaching(path):
    r = _session(path, (0.09, 0.0, 0.0))
    assert r.outcome == "halted" and "tunnel exit" in r.halt_reason
    assert r.steps == 1


def test_a_hold_at_the_start_with_the_force_outside_stalls_not_times_out(path):
    """A constant 8 N against a 0-4 N corridor: the first reversal reaches the start and holds;
    the policy ends it after stall_after_s (it ran until the time limit)."""
    r = _session(
        path,
        (0.0, 0.0, 0.0),
        force=np.array([0.0, 0.0, 8.0]),
        corridor=FlatCorridor(),
        stall_after_s=1.0,
    )
    assert r.outcome == "halted", r.halt_reason
    assert r.halt_reason.startswith("stalled: held at the start")
    assert r.duration_s < 2.0
