"""Cartesian DMP: reproduction, limb-length scaling, moved start/goal, movement_primitives oracle."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rehablfd.errors import ParameterError
from rehablfd.geometry import quaternion as quat
from rehablfd.learning import synthetic
from rehablfd.learning.dmp import CartesianDMP, DmpParams
from rehablfd.learning.trajectory import Trajectory

from .conftest import DEMO_LIMB_LENGTH_M, PATIENT_LIMB_LENGTHS_M

REPRO_POS_RMS_M = 1e-3  # issue 2: <= 1 mm RMS
REPRO_ANG_RMS_DEG = 0.5  # issue 2: <= 0.5 deg RMS
PERCEPTION_ANG_RMS_DEG = 1.0  # a noisy, filtered demo (see the test)
REACH_RATIO_RTOL = 0.01  # issue 2: R = D / L the same within 1 %
# movement_primitives' CartesianDMP (same demo, gains, basis), Euler at int_dt = 1e-4 s:
MP_WEIGHTS_RTOL = 1e-8
MP_POS_ATOL_M = 5e-5
MP_ANG_ATOL_DEG = 0.02
TRANSLATION_ATOL_M = 1e-9


def _rms(x: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.square(x))))


@pytest.mark.parametrize("exercise", synthetic.EXERCISES)
def test_reproduction_at_own_timing_and_limb_length(exercise: str) -> None:
    demo = synthetic.demonstration(exercise, n_samples=600, duration=5.0)
    dmp = CartesianDMP.fit(demo, DEMO_LIMB_LENGTH_M)
    out = dmp.rollout(DEMO_LIMB_LENGTH_M)
    np.testing.assert_allclose(out.times, demo.times, atol=1e-12)
    pos_err = np.linalg.norm(out.positions - demo.positions, axis=1)
    ang_err = np.degrees(quat.angle_between(out.quaternions, demo.quaternions))
    assert _rms(pos_err) <= REPRO_POS_RMS_M
    assert _rms(ang_err) <= REPRO_ANG_RMS_DEG


def test_reproduction_with_nonuniform_times() -> None:
    rng = np.random.default_rng(3)
    fine = synthetic.demonstration("elbow_flexion", n_samples=4001, duration=6.0)
    idx = np.sort(np.concatenate(([0, 4000], rng.choice(np.arange(1, 4000), 798, replace=False))))
    demo = Trajectory(fine.times[idx], fine.positions[idx], fine.quaternions[idx])
    out = CartesianDMP.fit(demo, DEMO_LIMB_LENGTH_M).rollout(DEMO_LIMB_LENGTH_M, dt=fine.times[5])
    ref = fine.positions[::5]
    assert _rms(np.linalg.norm(out.positions - ref, axis=1)) <= REPRO_POS_RMS_M


def test_reproduction_with_measurement_noise() -> None:
    """Forcing targets use second differences: the demo must be smooth (perception filters it).

    10 um of white noise at 120 Hz stays within the 1 mm goal; 0.1 mm already gives ~2 mm RMS
    (docs/learning.md).
    """
    rng = np.random.default_rng(4)
    clean = synthetic.demonstration("elbow_flexion", n_samples=720, duration=6.0)
    demo = Trajectory(
        clean.times, clean.positions + rng.normal(0, 1e-5, clean.positions.shape), clean.quaternions
    )
    out = CartesianDMP.fit(demo, DEMO_LIMB_LENGTH_M).rollout(DEMO_LIMB_LENGTH_M)
    assert _rms(np.linalg.norm(out.positions - clean.positions, axis=1)) <= REPRO_POS_RMS_M


def test_reach_ratio_is_the_same_for_every_patient(dmp: CartesianDMP) -> None:
    ratios = np.array([dmp.reference_path(L).length() / L for L in PATIENT_LIMB_LENGTHS_M])
    assert np.ptp(ratios) / ratios.mean() <= REACH_RATIO_RTOL
    unscaled = dmp.reference_path(DEMO_LIMB_LENGTH_M).length() / PATIENT_LIMB_LENGTHS_M[0]
    assert abs(unscaled / ratios[0] - 1.0) > 0.1  # the unscaled baseline would overshoot


@settings(max_examples=10, deadline=None)
@given(limb_length=st.floats(0.3, 1.0))
def test_scaling_is_exact_in_position_and_leaves_orientation(
    dmp: CartesianDMP, limb_length: float
) -> None:
    ref = dmp.rollout(DEMO_LIMB_LENGTH_M, dt=0.05)
    out = dmp.rollout(limb_length, dt=0.05)
    np.testing.assert_allclose(
        out.positions, ref.positions * limb_length / DEMO_LIMB_LENGTH_M, atol=1e-12
    )
    np.testing.assert_allclose(out.quaternions, ref.quaternions, atol=1e-12)
    ratio = out.path_length() / limb_length
    assert ratio == pytest.approx(ref.path_length() / DEMO_LIMB_LENGTH_M, rel=1e-9)


def test_moving_start_and_goal_together_translates_the_path(dmp: CartesianDMP) -> None:
    base = dmp.reference_path(0.55, n_knots=400)
    shift = np.array([0.02, -0.03, 0.01])
    moved = dmp.reference_path(
        0.55, base.start_position + shift, dmp.goal_position * 0.55 + shift, n_knots=400
    )
    np.testing.assert_allclose(
        moved.positions - base.positions, np.tile(shift, (400, 1)), atol=TRANSLATION_ATOL_M
    )


def test_moving_the_goal_blends_two_translations(dmp: CartesianDMP) -> None:
    """Each point moves by (1 - a) dg with a in [0, 1] the spring-damper's step response."""
    base = dmp.reference_path(0.55, n_knots=400)
    dg = np.array([0.0, 0.05, 0.0])
    moved = dmp.reference_path(0.55, goal=dmp.goal_position * 0.55 + dg, n_knots=400)
    disp = moved.positions - base.positions
    frac = disp @ dg / (dg @ dg)
    np.testing.assert_allclose(disp, np.outer(frac, dg), atol=TRANSLATION_ATOL_M)
    assert frac[0] == pytest.approx(0.0, abs=1e-12)
    assert np.all(np.diff(frac) >= -1e-12) and frac[-1] > 0.95  # monotone, reaches the goal


def test_moving_the_goal_orientation_reaches_it(dmp: CartesianDMP) -> None:
    goal_q = quat.multiply(quat.from_rotvec([0.0, 0.0, math.radians(10.0)]), dmp.goal_quaternion)
    moved = dmp.reference_path(0.55, goal_quaternion=goal_q, n_knots=400)
    base = dmp.reference_path(0.55, n_knots=400)
    end_err = math.degrees(float(quat.angle_between(moved.quaternions[-1], goal_q)))
    base_err = math.degrees(float(quat.angle_between(base.quaternions[-1], dmp.goal_quaternion)))
    assert end_err <= base_err + 0.5


def test_phase_conventions(dmp: CartesianDMP, path) -> None:
    assert dmp.s_end == pytest.approx(math.exp(-dmp.params.alpha_s))
    assert path.phases[0] == 1.0 and path.phases[-1] == pytest.approx(dmp.s_end)
    assert dmp.phase(dmp.tau) == pytest.approx(dmp.s_end)


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"n_basis": 1}, "n_basis"),
        ({"n_basis": 2.5}, "n_basis"),
        ({"alpha_z": -1.0}, "alpha_z"),
        ({"beta_z": math.nan}, "beta_z"),
        ({"alpha_s": 0.0}, "alpha_s"),
        ({"basis_overlap": 1.0}, "basis_overlap"),
        ({"regularisation": -1e-3}, "regularisation"),
    ],
)
def test_params_validation_names_the_field(kwargs: dict, field: str) -> None:
    with pytest.raises(ParameterError, match=field):
        DmpParams(**kwargs)


def test_entry_point_validation(demo: Trajectory, dmp: CartesianDMP) -> None:
    with pytest.raises(ParameterError, match="limb_length"):
        CartesianDMP.fit(demo, 0.0)
    with pytest.raises(ParameterError, match="Trajectory"):
        CartesianDMP.fit(demo.positions, 0.6)  # type: ignore[arg-type]
    with pytest.raises(ParameterError, match="limb_length"):
        dmp.reference_path(math.nan)
    with pytest.raises(ParameterError, match="start"):
        dmp.reference_path(0.5, start=[0.0, 0.0])
    with pytest.raises(ParameterError, match="n_knots"):
        dmp.reference_path(0.5, n_knots=3)
    with pytest.raises(ParameterError, match="dt"):
        dmp.rollout(0.5, dt=-0.01)


def test_fit_does_not_touch_the_demo(demo: Trajectory) -> None:
    before = demo.positions.copy()
    CartesianDMP.fit(demo, DEMO_LIMB_LENGTH_M, DmpParams(n_basis=10))
    np.testing.assert_array_equal(demo.positions, before)


def test_movement_primitives_is_the_same_dmp(demo: Trajectory) -> None:
    """Same demo, gains and basis: identical weights; rollouts within the integrators' error.

    movement_primitives' default RK4 position step evaluates the forcing term one output step
    late (at ``[t, t + dt/2, t + dt]`` for the step that ends at ``t``), a 1.6 mm offset on this
    demo; its Euler step has no such offset, so that is the one compared here.
    """
    mp_dmp = pytest.importorskip("movement_primitives.dmp")
    n_basis, lam = 20, 1e-6
    ours = CartesianDMP.fit(
        demo, DEMO_LIMB_LENGTH_M, DmpParams(n_basis=n_basis, regularisation=lam)
    )
    t = demo.times
    y = np.hstack((demo.positions / DEMO_LIMB_LENGTH_M, demo.quaternions))
    peer = mp_dmp.CartesianDMP(
        execution_time=t[-1], dt=t[1] - t[0], n_weights_per_dim=n_basis, int_dt=1e-4
    )
    peer.imitate(t, y, regularization_coefficient=lam)
    w = peer.get_weights().reshape(6, n_basis)
    np.testing.assert_allclose(
        w[:3].T, ours.weights_position, rtol=MP_WEIGHTS_RTOL, atol=1e-9 * np.abs(w).max()
    )
    np.testing.assert_allclose(
        w[3:].T, ours.weights_orientation, rtol=MP_WEIGHTS_RTOL, atol=1e-9 * np.abs(w).max()
    )
    t_peer, y_peer = peer.open_loop(step_function="euler")
    out = ours.rollout(DEMO_LIMB_LENGTH_M)
    np.testing.assert_allclose(t_peer, out.times, atol=1e-9)
    pos_err = np.linalg.norm(y_peer[:, :3] * DEMO_LIMB_LENGTH_M - out.positions, axis=1)
    ang_err = np.degrees(quat.angle_between(y_peer[:, 3:], out.quaternions))
    assert pos_err.max() <= MP_POS_ATOL_M
    assert ang_err.max() <= MP_ANG_ATOL_DEG


def _smooth_demo(seed: int, duration: float) -> Trajectory:
    """A random smooth 6-DoF movement that starts and ends at rest."""
    rng = np.random.default_rng(seed)
    u = np.linspace(0.0, 1.0, 600)
    ramp = synthetic.minimum_jerk(u)
    bumps = np.sin(np.pi * np.outer(u, np.arange(1, 4))) ** 2  # (n, 3), zero slope at both ends
    p = (
        rng.normal(0, 0.3, 3)
        + np.outer(ramp, rng.normal(0, 0.3, 3))
        + bumps @ rng.normal(0, 0.05, (3, 3))
    )
    rv = np.outer(ramp, rng.normal(0, 1.0, 3)) + bumps @ rng.normal(0, 0.3, (3, 3))
    return Trajectory(u * duration, p, quat.from_rotvec(rv))


@settings(max_examples=8, deadline=None)
@given(seed=st.integers(0, 10_000), duration=st.floats(2.0, 20.0))
def test_reproduction_property(seed: int, duration: float) -> None:
    demo = _smooth_demo(seed, duration)
    out = CartesianDMP.fit(demo, DEMO_LIMB_LENGTH_M).rollout(DEMO_LIMB_LENGTH_M)
    assert _rms(np.linalg.norm(out.positions - demo.positions, axis=1)) <= REPRO_POS_RMS_M
    assert (
        _rms(np.degrees(quat.angle_between(out.quaternions, demo.quaternions))) <= REPRO_ANG_RMS_DEG
    )


def test_a_demo_that_does_not_move() -> None:
    n = 50
    demo = Trajectory(
        np.linspace(0, 2, n), np.tile([0.1, 0.2, -0.5], (n, 1)), np.tile([1.0, 0, 0, 0], (n, 1))
    )
    path = CartesianDMP.fit(demo, DEMO_LIMB_LENGTH_M).reference_path(0.5, n_knots=50)
    assert path.length() == pytest.approx(0.0, abs=1e-12)
    np.testing.assert_allclose(
        path.sample(0.5).position, np.array([0.1, 0.2, -0.5]) * 0.5 / DEMO_LIMB_LENGTH_M
    )


@pytest.mark.parametrize("sweep_deg", [170.0, 200.0, 300.0])
def test_orientation_sweeps_past_180_degrees(sweep_deg: float) -> None:
    """Start-to-goal rotations near and beyond 180° (a wide pronation-supination sweep): the
    orientation error stays on one continuous branch of 2 log (no short-way flip)."""
    n, duration = 1200, 4.0
    u = np.linspace(0.0, 1.0, n)
    angle = math.radians(sweep_deg) * synthetic.minimum_jerk(u)
    rv = np.outer(angle, [0.0, 0.6, 0.8]) + np.outer(0.3 * np.sin(np.pi * u) ** 2, [1.0, 0.0, 0.0])
    p = np.column_stack((0.3 * u, 0.1 * np.sin(np.pi * u), -0.5 + 0 * u))
    demo = Trajectory(u * duration, p, quat.from_rotvec(rv))
    out = CartesianDMP.fit(demo, DEMO_LIMB_LENGTH_M).rollout(DEMO_LIMB_LENGTH_M)
    assert (
        _rms(np.degrees(quat.angle_between(out.quaternions, demo.quaternions))) <= REPRO_ANG_RMS_DEG
    )


def test_moved_goal_quaternion_sign_does_not_matter(dmp: CartesianDMP) -> None:
    a = dmp.reference_path(0.55, goal_quaternion=dmp.goal_quaternion, n_knots=200)
    b = dmp.reference_path(0.55, goal_quaternion=-dmp.goal_quaternion, n_knots=200)
    np.testing.assert_allclose(a.quaternions, b.quaternions, atol=1e-12)


def test_perception_like_demo_not_starting_at_rest() -> None:
    """1 mm / 1° of white noise, low-passed at 6 Hz (zero phase) like perception's output: the
    demo does not start at rest, the DMP starts with the demonstrated rates.

    The remaining orientation error is the 50-basis representation smoothing the 6 Hz band
    (150 basis functions: 0.23°), hence the looser orientation bound here.
    """
    from scipy.signal import butter, filtfilt

    rng = np.random.default_rng(0)
    fps = 30.0
    clean = synthetic.demonstration("shoulder_abduction", n_samples=181, duration=6.0)
    b, a = butter(2, 6.0 / (fps / 2.0))
    pos = filtfilt(b, a, clean.positions + rng.normal(0, 1e-3, clean.positions.shape), axis=0)
    rv = filtfilt(b, a, rng.normal(0, math.radians(1.0), (clean.n_samples, 3)), axis=0)
    demo = Trajectory(clean.times, pos, quat.multiply(quat.from_rotvec(rv), clean.quaternions))
    dmp = CartesianDMP.fit(demo, DEMO_LIMB_LENGTH_M)
    assert np.linalg.norm(dmp.start_velocity) > 0.0
    out = dmp.rollout(DEMO_LIMB_LENGTH_M)
    assert _rms(np.linalg.norm(out.positions - demo.positions, axis=1)) <= REPRO_POS_RMS_M
    assert (
        _rms(np.degrees(quat.angle_between(out.quaternions, demo.quaternions)))
        <= PERCEPTION_ANG_RMS_DEG
    )
