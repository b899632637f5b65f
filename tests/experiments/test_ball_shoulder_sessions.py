"""The ball shoulder end to end: a clean forward flexion to 120° and the horizontal sweep at
shoulder height (where the hinge chain locked and halted at 50 N: that test fails on it), learned
and run passively on the simulated patient at the demonstrator's size; ground truth from the
simulator."""

from __future__ import annotations

import numpy as np
import pytest

from rehablfd.experiments.session import simulate_session
from rehablfd.experiments.straps import straps_for_path
from rehablfd.geometry import quaternion as quat
from rehablfd.learning.dmp import CartesianDMP
from rehablfd.learning.exercise import Exercise
from rehablfd.learning.trajectory import Trajectory
from rehablfd.patients.library import LibraryExercise, Pose, arm_frames, wrist_path

pytestmark = pytest.mark.sim

LIMB_M = 0.57
#: under the 50 N hard limit: a relaxed arm lifted by the wrist carries its weight (≈ 17 N at the
#: horizontal) and the shoulder's linear spring (5 N m/rad: ≈ 17 N at 110°); measured 39.3 N at
#: the demonstration's pace (the hinge chain, which passes its lock at 90° here once, 41.4 N: this
#: test guards the ball's reach; the sweep below is the one the chain failed)
FLEXION_PEAK_N = 45.0
#: the sweep at shoulder height: the weight alone (measured 20.3 N; the hinge chain: 50.3 N, halted)
SWEEP_PEAK_N = 25.0
#: the elevation the flexion must reach [deg] (demonstrated 120°; the strapped elbow and the
#: girdle give a little)
FLEXION_REACHED_DEG = 115.0
#: the sweep's plane of elevation excursion (demonstrated 60°) [deg]
SWEEP_TOL_DEG = 5.0


def _exercise(
    name: str, times: np.ndarray, positions: np.ndarray, quaternions: np.ndarray
) -> Exercise:
    traj = Trajectory(times=times, positions=positions, quaternions=quaternions)
    return Exercise(name, CartesianDMP.fit(traj, LIMB_M), source="synthetic")


def _run(ex: Exercise):  # type: ignore[no-untyped-def]
    path = ex.dmp.reference_path(LIMB_M)
    holds = dict.fromkeys(straps_for_path(path.positions, path.quaternions, LIMB_M))
    return simulate_session(
        ex,
        mode="passive",
        limb_length=LIMB_M,
        scenario="nominal",
        corridor=None,
        joint_holds=holds or None,
        alpha=1.0,
    )


def test_forward_flexion_to_120_degrees_completes_far_under_the_limit() -> None:
    lib = LibraryExercise(
        "flexion_120",
        "forward flexion 5° -> 120°, elbow 10°",
        "elevation",
        (Pose(90, 5, 0, 10, 0), Pose(90, 120, 0, 10, 0)),
    )
    times = np.arange(201) / 50.0
    _, wrists, frames = arm_frames(lib.poses(times, 4.0), 0.545 * LIMB_M, 0.455 * LIMB_M)
    q = quat.make_continuous(np.array([quat.from_matrix(r) for r in frames]))
    s = _run(_exercise("forward_flexion", times, wrists, q))
    assert s.summary["outcome"] == "completed", s.summary["halt_reason"]
    assert s.summary["peak_force_n"] < FLEXION_PEAK_N
    elevation = s.ground_truth["elevation"]
    assert np.nanmax(elevation) > FLEXION_REACHED_DEG


def test_the_horizontal_sweep_at_shoulder_height_completes_without_the_force_climbing() -> None:
    t, p, q = wrist_path("horizontal_abduction", LIMB_M, duration_s=4.0, fps=50.0)
    s = _run(_exercise("horizontal_abduction", t, p, q))
    assert s.summary["outcome"] == "completed", s.summary["halt_reason"]
    assert s.summary["peak_force_n"] < SWEEP_PEAK_N
    plane = s.ground_truth["plane_of_elevation"]
    assert np.nanmax(plane) - np.nanmin(plane) == pytest.approx(60.0, abs=SWEEP_TOL_DEG)
    assert np.all(
        np.abs(s.ground_truth["elevation"] - 90.0) < 15.0
    )  # at shoulder height throughout
