"""ReferencePath: the path depends on the phase only (any pace, stops, reversals), fast and exact."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rehablfd.errors import ParameterError
from rehablfd.geometry import quaternion as quat
from rehablfd.learning.dmp import CartesianDMP
from rehablfd.learning.reference import ReferencePath

PACE_POS_ATOL_M = 1e-4  # issue 2: any phase profile traces the same path to <= 0.1 mm
PACE_ANG_ATOL_DEG = 0.01  # ... and <= 0.01 deg
RETRACE_ATOL_M = 1e-12  # a reversal retraces the path: same phase, same pose, to rounding
FAST_VS_REFERENCE_ATOL = 1e-10  # the float-math sample() against the numpy reference below
FD_RTOL = 1e-4  # finite-difference checks of dp_ds and omega_ds


def reference_sample(path: ReferencePath, s: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Slow, obviously-correct evaluation (the pre-speed-up implementation): Hermite basis
    functions and the quaternion library."""
    ks, kp, kq = path.phases[::-1], path.positions[::-1], path.quaternions[::-1]
    dp = np.gradient(kp, ks, axis=0, edge_order=2)
    k = min(int(np.searchsorted(ks, s, side="right")) - 1, len(ks) - 2)
    h = ks[k + 1] - ks[k]
    u = (s - ks[k]) / h
    h00, h10, h01, h11 = (
        2 * u**3 - 3 * u**2 + 1,
        u**3 - 2 * u**2 + u,
        -2 * u**3 + 3 * u**2,
        u**3 - u**2,
    )
    pos = h00 * kp[k] + h10 * h * dp[k] + h01 * kp[k + 1] + h11 * h * dp[k + 1]
    omega = quat.to_rotvec(quat.multiply(kq[k + 1], quat.conjugate(kq[k]))) / h
    q = quat.multiply(quat.exp(0.5 * omega * (s - ks[k])), kq[k])
    return pos, q, omega


def test_sample_matches_the_reference_implementation(path: ReferencePath) -> None:
    for s in np.random.default_rng(0).uniform(path.s_end, 1.0, 300):
        got = path.sample(float(s))
        pos, q, omega = reference_sample(path, float(s))
        np.testing.assert_allclose(got.position, pos, atol=FAST_VS_REFERENCE_ATOL)
        np.testing.assert_allclose(got.quaternion, q, atol=FAST_VS_REFERENCE_ATOL)
        np.testing.assert_allclose(got.omega_ds, omega, rtol=1e-9, atol=1e-12)


def test_sample_many_equals_sample(path: ReferencePath) -> None:
    phases = np.concatenate(
        (np.random.default_rng(1).uniform(-0.1, 1.1, 200), path.phases[:5], [path.s_end])
    )
    many = path.sample_many(phases)
    for i, s in enumerate(phases):
        one = path.sample(float(s))
        np.testing.assert_allclose(many.positions[i], one.position, atol=1e-12)
        np.testing.assert_allclose(many.dp_ds[i], one.dp_ds, atol=1e-9)
        np.testing.assert_allclose(many.quaternions[i], one.quaternion, atol=1e-12)
        np.testing.assert_allclose(many.omega_ds[i], one.omega_ds, atol=1e-9)


def test_knots_are_reproduced_exactly(path: ReferencePath) -> None:
    for k in (0, 1, 500, 1998, 1999):
        smp = path.sample(float(path.phases[k]))
        np.testing.assert_allclose(smp.position, path.positions[k], atol=1e-12)
        assert quat.angle_between(smp.quaternion, path.quaternions[k]) < 1e-7


@settings(max_examples=30, deadline=None)
@given(
    steps=st.lists(st.floats(-0.02, 0.02, allow_nan=False), min_size=5, max_size=200),
    start=st.floats(0.02, 1.0),
)
def test_any_phase_profile_traces_the_dmp_path(
    dmp: CartesianDMP, path: ReferencePath, steps: list[float], start: float
) -> None:
    """Slow, fast, stop-and-go and backwards: every pose lies on the DMP's own (time-integrated)
    path at that phase — compared with an independent RK4 rollout, not with the table."""
    phases = np.clip(start + np.cumsum(steps), path.s_end, 1.0)
    times = -np.log(phases) * dmp.tau / dmp.params.alpha_s
    order = np.argsort(times)
    grid = np.concatenate(([0.0], times[order]))
    grid = np.unique(grid)
    truth = dmp._integrate(grid, *dmp._endpoints(0.55, None, None, None, None))
    lookup = {t: row for t, row in zip(grid, truth)}
    for s, t in zip(phases, times):
        smp = path.sample(float(s))
        row = lookup[t]
        assert np.linalg.norm(smp.position - 0.55 * row[:3]) <= PACE_POS_ATOL_M
        assert (
            math.degrees(float(quat.angle_between(smp.quaternion, row[6:10]))) <= PACE_ANG_ATOL_DEG
        )


@settings(max_examples=30, deadline=None)
@given(forward=st.lists(st.floats(1e-5, 5e-3), min_size=2, max_size=100))
def test_reversal_retraces_the_path_travelled(path: ReferencePath, forward: list[float]) -> None:
    phases = 1.0 - np.cumsum(forward)
    phases = phases[phases > path.s_end]
    out = [path.sample(float(s)) for s in phases]
    back = [path.sample(float(s)) for s in phases[::-1]][::-1]
    for a, b in zip(out, back):
        np.testing.assert_allclose(a.position, b.position, atol=RETRACE_ATOL_M)
        np.testing.assert_allclose(a.quaternion, b.quaternion, atol=RETRACE_ATOL_M)


def test_derivatives_match_finite_differences(path: ReferencePath) -> None:
    for s in (0.9, 0.5, 0.2, 0.05):
        eps = 1e-6
        smp = path.sample(s)
        fd = (path.sample(s + eps).position - path.sample(s - eps).position) / (2 * eps)
        np.testing.assert_allclose(smp.dp_ds, fd, rtol=FD_RTOL, atol=1e-6 * np.abs(fd).max())
        dq = quat.multiply(
            path.sample(s + eps).quaternion, quat.conjugate(path.sample(s - eps).quaternion)
        )
        np.testing.assert_allclose(
            smp.omega_ds, quat.to_rotvec(dq) / (2 * eps), rtol=1e-3, atol=1e-6
        )


def test_velocity_is_dp_ds_times_pace(dmp: CartesianDMP, path: ReferencePath) -> None:
    """At the nominal pace s_dot = -alpha_s s / tau, dp_ds * s_dot is the DMP's own velocity."""
    t = 2.0
    s = float(dmp.phase(t))
    s_dot = -dmp.params.alpha_s * s / dmp.tau
    row = dmp._integrate(np.array([0.0, t]), *dmp._endpoints(0.55, None, None, None, None))[-1]
    np.testing.assert_allclose(path.sample(s).dp_ds * s_dot, 0.55 * row[3:6], rtol=1e-4, atol=1e-7)
    np.testing.assert_allclose(path.sample(s).omega_ds * s_dot, row[10:13], rtol=1e-3, atol=1e-6)


def test_outside_the_range_holds_the_ends(path: ReferencePath) -> None:
    before, after = path.sample(1.5), path.sample(0.0)
    np.testing.assert_array_equal(before.position, path.start_position)
    np.testing.assert_array_equal(after.position, path.goal_position)
    assert not before.dp_ds.any() and not after.omega_ds.any()
    assert path.progress(1.0) == 0.0 and path.progress(path.s_end) == 1.0


def test_progress_is_the_share_of_the_demonstration_time(path: ReferencePath) -> None:
    """s = exp(-alpha_s t / tau): half the demonstration's time is progress 0.5 (conventions.md)."""
    assert path.progress(math.sqrt(path.s_end)) == pytest.approx(0.5, abs=1e-12)
    assert path.progress(0.0) == 1.0 and math.isnan(path.progress(float("nan")))


def test_samples_are_independent_arrays(path: ReferencePath) -> None:
    a = path.sample(0.5)
    a.position[:] = 0.0
    assert path.sample(0.5).position.any()


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_non_finite_phase_raises(path: ReferencePath, bad: float) -> None:
    with pytest.raises(ParameterError, match="NaN or inf"):
        path.sample(bad)


def test_table_validation() -> None:
    s = np.linspace(1.0, 0.1, 10)
    p = np.zeros((10, 3))
    q = np.tile([1.0, 0, 0, 0], (10, 1))
    with pytest.raises(ParameterError, match="decrease strictly"):
        ReferencePath(s[::-1], p, q)
    with pytest.raises(ParameterError, match="do not match"):
        ReferencePath(s, p[:5], q)
    with pytest.raises(ParameterError, match="at least 4"):
        ReferencePath(s[:3], p[:3], q[:3])


def test_reference_velocities(path: ReferencePath) -> None:
    smp = path.sample(0.4)
    np.testing.assert_array_equal(smp.linear_velocity(-0.5), -0.5 * smp.dp_ds)
    np.testing.assert_array_equal(smp.angular_velocity(-0.5), -0.5 * smp.omega_ds)
