"""The speedL emulation on its own (no simulator): damped least squares, joint limits, latency,
acceleration ramp, the exact first-order lag."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rehablfd.errors import ParameterError
from rehablfd.sim import ur5e_dh
from rehablfd.sim.servo import (
    DampedLeastSquares,
    ServoConfig,
    SpeedLServo,
    dls_damping,
    dls_joint_velocities,
    limit_joint_velocities,
)

EXACT_ATOL = 1e-9
QD_ATOL_RAD_S = 1e-9  # cached vs reference damped least squares [rad/s]
Q_HOME = np.array([0.0, -1.9, 1.9, -1.57, -1.57, 0.0])


def dh_jacobian(q: np.ndarray, tcp_offset: float = 0.1) -> np.ndarray:
    """TCP Jacobian (v, ω) in the base frame by central finite differences of the DH FK."""

    def pose(qq: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        t = ur5e_dh.fk_flange(qq)
        return t[:3, :3] @ np.array([0, 0, tcp_offset]) + t[:3, 3], t[:3, :3]

    jac = np.zeros((6, 6))
    h = 1e-6
    for i in range(6):
        dq = np.zeros(6)
        dq[i] = h
        p1, r1 = pose(q + dq)
        p0, r0 = pose(q - dq)
        jac[:3, i] = (p1 - p0) / (2 * h)
        w = (r1 - r0) / (2 * h) @ pose(q)[1].T  # skew(ω)
        jac[3:, i] = (w[2, 1], w[0, 2], w[1, 0])
    return jac


@settings(max_examples=30, deadline=None)
@given(st.lists(st.floats(-0.3, 0.3), min_size=6, max_size=6))
def test_dls_is_the_exact_inverse_away_from_singularities(dq: list[float]) -> None:
    jac = dh_jacobian(Q_HOME + np.array(dq))
    twist = np.array([0.05, -0.02, 0.03, 0.1, 0.0, -0.2])
    if dls_damping(float(np.linalg.svd(jac, compute_uv=False)[-1]), 0.04, 0.04) == 0.0:
        np.testing.assert_allclose(
            jac @ dls_joint_velocities(jac, twist, 0.04, 0.04), twist, atol=EXACT_ATOL
        )


def test_dls_is_bounded_at_a_wrist_singularity() -> None:
    q = Q_HOME.copy()
    q[4] = 0.0  # wrist 2 at zero: wrist 1 and wrist 3 axes align
    jac = dh_jacobian(q)
    lam2 = dls_damping(float(np.linalg.svd(jac, compute_uv=False)[-1]), 0.04, 0.04)
    assert lam2 == pytest.approx(0.04**2, rel=1e-3), "full damping at the singularity"
    twist = np.array([0.0, 0.0, 0.0, 0.3, 0.3, 0.3])
    qd = dls_joint_velocities(jac, twist, 0.04, 0.04)
    # ‖q̇‖ ≤ ‖v‖ / (2 λ) for damped least squares
    assert (
        np.all(np.isfinite(qd)) and np.linalg.norm(qd) <= np.linalg.norm(twist) / (2 * 0.04) + 1e-9
    )
    # and the damped solution equals the SVD form V diag(σ/(σ²+λ²)) Uᵀ v
    u, s, vt = np.linalg.svd(jac)
    np.testing.assert_allclose(qd, vt.T @ (s / (s * s + lam2) * (u.T @ twist)), atol=1e-9)


def test_cached_dls_equals_the_svd_form_through_a_wrist_singularity() -> None:
    """The servo's DampedLeastSquares (SVD only when Weyl's bound cannot rule out damping) gives
    the reference dls_joint_velocities at every period of a sweep through wrist 2 = 0."""
    solver = DampedLeastSquares(0.04, 0.04)
    twist = np.array([0.05, -0.02, 0.03, 0.3, 0.1, -0.2])
    n = 400
    damped = 0
    for w2 in np.linspace(-0.6, 0.6, n):  # 3 mrad per period: faster than a session's wrist
        q = Q_HOME.copy()
        q[4] = w2
        q[0] = 0.5 * w2  # other joints move too
        jac = dh_jacobian(q)
        reference = dls_joint_velocities(jac, twist, 0.04, 0.04)
        np.testing.assert_allclose(solver(jac, twist), reference, rtol=1e-9, atol=QD_ATOL_RAD_S)
        damped += dls_damping(float(np.linalg.svd(jac, compute_uv=False)[-1]), 0.04, 0.04) > 0.0
    assert damped > 0, "the sweep crosses the damped region"
    assert solver.svd_count + solver.solve_count == n
    assert solver.solve_count > n // 2, "away from the singularity no SVD is taken"


def test_joint_limits_slow_motion_towards_them_and_keep_direction_under_speed_limit() -> None:
    margin = 0.15
    q = np.zeros(6)
    q[2] = math.pi - 0.05  # elbow 0.05 rad below its upper limit
    qd = limit_joint_velocities(q, np.array([0.0, 0.0, 1.0, 0.0, 0.0, 0.0]), margin)
    assert qd[2] == pytest.approx(0.05 / margin)
    qd = limit_joint_velocities(q, np.array([0.0, 0.0, -1.0, 0.0, 0.0, 0.0]), margin)
    assert qd[2] == -1.0, "moving away from the limit is not slowed"
    q[2] = math.pi + 0.01  # beyond
    assert limit_joint_velocities(q, np.array([0, 0, 1.0, 0, 0, 0]), margin)[2] == 0.0
    fast = np.array([10.0, -5.0, 0.0, 0.0, 0.0, 1.0])
    out = limit_joint_velocities(np.zeros(6), fast, margin)
    assert np.max(np.abs(out)) == pytest.approx(math.pi)
    np.testing.assert_allclose(out / np.linalg.norm(out), fast / np.linalg.norm(fast))


def run_servo(
    cfg: ServoConfig, command: np.ndarray, acc: float, periods: int, n_sub: int = 2
) -> np.ndarray:
    """Joint velocity q̇ (periods, 6) of the lag output with J = I."""
    s = SpeedLServo(cfg, np.zeros(6))
    s.command(command, acc)
    out = []
    for _ in range(periods):
        s.begin_period(np.eye(6), np.zeros(6))
        s.period_references(cfg.period / n_sub, n_sub)
        out.append(s.qd.copy())
    return np.array(out)


def test_latency_is_whole_periods() -> None:
    cmd = np.array([0.1, 0, 0, 0, 0, 0])
    for latency, dead in ((0.0, 0), (0.002, 1), (0.006, 3)):
        qd = run_servo(
            ServoConfig(latency=latency, max_acceleration=1e3, max_angular_acceleration=1e3),
            cmd,
            1e3,
            6,
        )
        assert np.all(qd[:dead, 0] == 0.0) and qd[dead, 0] > 0.0, (latency, qd[:, 0])


def test_lag_is_the_exact_first_order_solution() -> None:
    cfg = ServoConfig(
        latency=0.0, max_acceleration=1e3, max_angular_acceleration=1e3, time_constant=0.01
    )
    qd = run_servo(cfg, np.array([0.1, 0, 0, 0, 0, 0]), 1e3, 20)
    t = 0.002 * np.arange(1, 21)
    np.testing.assert_allclose(qd[:, 0], 0.1 * (1 - np.exp(-t / 0.01)), atol=1e-12)
    # the per-sub-step and the per-period integrations agree
    a = SpeedLServo(cfg, np.zeros(6))
    b = SpeedLServo(cfg, np.zeros(6))
    for s in (a, b):
        s.command(np.array([0.0, 0.1, 0.0, 0.0, 0.2, 0.0]), 1e3)
        s.begin_period(np.eye(6), np.zeros(6))
    q, qd_, qdd = a.period_references(0.0005, 4)
    for k in range(4):
        qk, qdk, qddk = b.substep(0.0005)
        np.testing.assert_allclose((q[k], qd_[k], qdd[k]), (qk, qdk, qddk), atol=1e-15)


def test_acceleration_ramp_clips_to_the_robot_limit() -> None:
    cfg = ServoConfig(latency=0.0)
    s = SpeedLServo(cfg, np.zeros(6))
    s.command(np.array([0.3, 0.0, 0.0, 0.0, 0.0, 1.0]), 10.0)
    s.begin_period(np.eye(6), np.zeros(6))
    np.testing.assert_allclose(s.twist_active[:3], [2.0 * 0.002, 0, 0])  # 2 m/s², not 10
    np.testing.assert_allclose(s.twist_active[3:], [0, 0, 4.0 * 0.002])
    s.stop()
    s.begin_period(np.eye(6), np.zeros(6))
    assert s.twist_active[0] == pytest.approx(0.0), "speedStop decelerates at 10 m/s²"


def test_command_clips_speed_and_returns_a_copy() -> None:
    s = SpeedLServo(ServoConfig(), np.zeros(6))
    tw = np.array([3.0, 0.0, 4.0, 0.0, 6.0, 0.0])
    out = s.command(tw, 1.0)
    assert np.linalg.norm(out[:3]) == pytest.approx(1.0) and np.linalg.norm(
        out[3:]
    ) == pytest.approx(2.0)
    np.testing.assert_allclose(out[:3] / np.linalg.norm(out[:3]), [0.6, 0.0, 0.8])
    assert tw[0] == 3.0


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("time_constant", 0.0),
        ("latency", 0.003),
        ("max_acceleration", -1.0),
        ("tcp_force_limit", float("inf")),
    ],
)
def test_config_validation_names_the_field(field: str, value: float) -> None:
    with pytest.raises(ParameterError, match=field):
        ServoConfig(**{field: value})
