"""The fault matrix's quick subset: every exercise, mode, scenario and F/T fault at least once, each
against its expected outcome, with the invariants "0 unsafe samples" and "never a timeout"
(the full matrix: scripts/fault_matrix.py, counts in docs/reliability.md)."""

from __future__ import annotations

import math
import os

import numpy as np
import pytest

os.environ.setdefault("MUJOCO_GL", "egl")

from rehablfd.backends.faults import FAULT_KINDS, FaultyFtBackend, SensorFault
from rehablfd.backends.ideal import IdealKinematicBackend
from rehablfd.errors import ParameterError
from rehablfd.experiments.common import EXERCISES
from rehablfd.experiments.fault_matrix import (
    FAULTS,
    MODES,
    QUICK_CASES,
    MatrixRunner,
    unsafe_samples,
)
from rehablfd.experiments.scenarios import SCENARIOS

#: a reversal is decided in the step that sees the violation (reaction_times: first violating
#: sample to the REVERSAL_START step), or one period later with the debounce [s]
REACTION_TOL_S = 0.002 + 1e-9
HARD_LIMIT_N = 50.0


@pytest.fixture(scope="module")
def runner():
    """CI calibrates on one repetition (the full matrix on two, as the demo does)."""
    return MatrixRunner(quick=True, calibration_repetitions=1)


def test_the_quick_subset_covers_every_row_and_column():
    assert {c.exercise for c in QUICK_CASES} == {s.name for s in EXERCISES}
    assert {c.mode for c in QUICK_CASES} == set(MODES)
    assert {c.scenario for c in QUICK_CASES if c.fault is None} == set(SCENARIOS)
    assert {c.fault for c in QUICK_CASES if c.fault} == set(FAULTS) == set(FAULT_KINDS)
    for joint_scenario in (
        "spasm",
        "rom-block",
    ):  # their signature depends on the exercise's geometry
        assert {
            c.exercise for c in QUICK_CASES if c.scenario == joint_scenario and not c.fault
        } == {s.name for s in EXERCISES}


@pytest.mark.slow
@pytest.mark.parametrize("case", QUICK_CASES, ids=str)
def test_case_meets_its_expectation(runner, case):
    r = runner.run(case)
    assert r.ok, f"{case}: {'; '.join(r.problems)} (expected {r.expected})"
    assert r.unsafe_samples == 0
    assert r.outcome != "timeout"
    assert all(rt <= REACTION_TOL_S for rt in r.reaction_time_s), r.reaction_time_s


def test_unsafe_samples_counts_a_sample_over_the_limit_that_did_not_halt():
    log = {
        "fx": np.array([10.0, 51.0, 52.0]),
        "fy": np.zeros(3),
        "fz": np.zeros(3),
        "state": np.array([0.0, 0.0, 2.0]),
    }
    assert unsafe_samples(log, HARD_LIMIT_N) == 1  # the second sample should have halted
    log["fx"][2] = math.nan
    assert unsafe_samples(log, HARD_LIMIT_N) == 1


def _ideal(force):
    return IdealKinematicBackend(
        np.zeros(3),
        np.array([1.0, 0, 0, 0]),
        force_script=lambda t, p, q: np.concatenate([force(t), np.zeros(3)]),
    )


def _wrenches(fault, n=12, force=lambda t: np.array([1.0 + t, 2.0, 3.0])):
    b = FaultyFtBackend(_ideal(force), fault)
    out = []
    with b:
        for _ in range(n):
            r = b.read()
            out.append((r.stamp, np.asarray(r.wrench[:3], dtype=float)))
            b.wait_period()
    return b, out


def test_each_injected_fault_corrupts_from_its_onset():
    onset = 0.01  # the 6th reading
    b, nan = _wrenches(SensorFault("nan", onset))
    assert all(np.all(np.isfinite(w)) for _, w in nan[:5]) and all(
        np.all(np.isnan(w)) for _, w in nan[5:]
    )
    assert b.onset_stamp == pytest.approx(onset)
    _, frozen = _wrenches(SensorFault("frozen", onset))
    assert all(np.array_equal(w, frozen[4][1]) for _, w in frozen[5:])
    assert frozen[-1][0] > frozen[5][0]  # the stamp runs on
    _, spike = _wrenches(SensorFault("spike", onset, magnitude=60.0))
    assert [round(w[0] - 1.0 - s, 9) for s, w in spike] == [0.0] * 5 + [60.0] + [0.0] * 6
    _, drop = _wrenches(SensorFault("dropout", onset, duration=0.006))
    assert [s for s, _ in drop[5:8]] == [drop[4][0]] * 3 and drop[8][0] > drop[4][0]
    _, bias = _wrenches(SensorFault("bias", onset, magnitude=100.0))
    assert bias[-1][1][0] - (1.0 + bias[-1][0]) == pytest.approx(100.0 * (bias[-1][0] - onset))
    _, late = _wrenches(SensorFault("latency", onset, magnitude=0.004))
    assert [w[0] for _, w in late[5:]] == pytest.approx(
        [1.0 + s for s, _ in late[3:-2]]
    )  # 2 periods late


@pytest.mark.parametrize(
    "bad",
    [
        {"kind": "melted"},
        {"kind": "spike", "magnitude": math.nan},
        {"kind": "bias", "t_start": -1.0},
        {"kind": "nan", "direction": (0, 0, 0)},
    ],
)
def test_a_bad_fault_is_refused_with_its_name(bad):
    with pytest.raises(
        ParameterError, match=bad["kind"] if bad["kind"] != "melted" else "unknown kind"
    ):
        SensorFault(**bad)
