"""The simulated UR5e backend: the shared backend contract and the speedL emulation, measured.

The servo figures are measured from the simulator's TCP velocity (ground truth of the physics,
not the emulation's internal state) after a step command.
"""

from __future__ import annotations

import numpy as np
import pytest
from contract import CONTRACT_CHECKS

from rehablfd.backends.base import Backend
from rehablfd.backends.mujoco_ur5e import MujocoUR5eBackend
from rehablfd.errors import ParameterError
from rehablfd.sim.behaviours import Relaxed, Spasm
from rehablfd.sim.scene import SimConfig
from rehablfd.sim.sensor import FtNoise
from rehablfd.sim.servo import ServoConfig
from rehablfd.sim.world import SimWorld

pytestmark = pytest.mark.sim

PERIOD_S = 0.002
LATENCY_ATOL_S = 0.001  # [s] the measured dead time vs the configured 2 ms
TIME_CONSTANT_RTOL = 0.15  # the measured 63 % rise vs the configured 10 ms
ACCEL_RTOL = 0.05  # the measured ramp slope vs the 2 m/s² limit
STOP_SPEED_ATOL = 1e-3  # [m/s] left after speedStop has had time to act
JITTER_N = 1.0  # [N] largest step-to-step change of the reading in an admittance loop

FAST_SERVO = ServoConfig(max_acceleration=1e3, max_angular_acceleration=2e3)  # no ramp: pure lag


@pytest.fixture(scope="module")
def world() -> SimWorld:
    return SimWorld(config=SimConfig(visual_meshes=False))


def fresh(
    world: SimWorld, servo: ServoConfig | None = None, noise: FtNoise | None = None
) -> MujocoUR5eBackend:
    world.reset()
    world.set_behaviour(Relaxed())
    return MujocoUR5eBackend(
        world, ft_noise=noise if noise is not None else FtNoise.ideal(), servo=servo
    )


@pytest.mark.parametrize("check", CONTRACT_CHECKS, ids=lambda c: c.__name__)
def test_backend_contract(check, world: SimWorld) -> None:
    # the contract's zeroing tolerance (0.5 N) is below the default noise (0.8 N per axis):
    # run it with a quiet sensor; the noise model has its own tests (tests/sim/test_sensor.py)
    quiet = FtNoise(force_std=0.05, torque_std=0.005)
    check(lambda: fresh(world, noise=quiet))


def step_response(
    world: SimWorld,
    servo: ServoConfig,
    speed: float,
    acceleration: float,
    n_before: int = 10,
    n_after: int = 120,
) -> tuple[np.ndarray, np.ndarray, float]:
    """(times [s], measured TCP speed along the command [m/s], time of the send [s])."""
    b = fresh(world, servo)
    direction = np.array([0.0, 0.0, 1.0])
    ts, vs = [], []
    t_send = np.nan
    with b:
        for k in range(n_before + n_after):
            r = b.read()
            ts.append(r.stamp)
            vs.append(float(r.tcp_twist[:3] @ direction))
            if k == n_before:
                t_send = r.stamp
            b.send(
                np.concatenate((speed * direction, np.zeros(3))) if k >= n_before else np.zeros(6),
                acceleration,
            )
            b.wait_period()
    return np.array(ts), np.array(vs), t_send


def test_step_response_latency_and_time_constant(world: SimWorld) -> None:
    speed = 0.05
    ts, vs, t_send = step_response(world, FAST_SERVO, speed, 1e3)
    moving = ts[np.argmax(vs > 0.02 * speed)]
    # the first sample above 2 % comes one period after motion started: interpolate the onset
    i = int(np.argmax(vs > 0.02 * speed))
    onset = ts[i - 1] + (ts[i] - ts[i - 1]) * (0.0 - vs[i - 1]) / (vs[i] - vs[i - 1])
    latency = onset - t_send
    assert abs(latency - 0.002) <= LATENCY_ATOL_S, (
        f"latency {latency * 1e3:.2f} ms (first motion at {moving:.4f} s)"
    )
    j = int(np.argmax(vs > (1 - np.exp(-1)) * speed))
    t63 = ts[j - 1] + (ts[j] - ts[j - 1]) * ((1 - np.exp(-1)) * speed - vs[j - 1]) / (
        vs[j] - vs[j - 1]
    )
    tau = t63 - onset
    assert abs(tau - 0.010) <= TIME_CONSTANT_RTOL * 0.010, f"time constant {tau * 1e3:.2f} ms"
    assert abs(vs[-1] - speed) < 0.01 * speed, f"final speed {vs[-1]} m/s, commanded {speed}"


def test_step_response_acceleration_limit(world: SimWorld) -> None:
    speed = 0.2
    ts, vs, _ = step_response(world, ServoConfig(), speed, 5.0)  # 5 m/s² asked, 2 allowed
    mid = (vs > 0.3 * speed) & (vs < 0.7 * speed)
    slope = np.polyfit(ts[mid], vs[mid], 1)[0]
    assert abs(slope - 2.0) <= ACCEL_RTOL * 2.0, f"ramp slope {slope:.3f} m/s², limit 2"
    # a smaller requested acceleration is honoured
    ts, vs, _ = step_response(world, ServoConfig(), 0.1, 0.5, n_after=300)
    mid = (vs > 0.3 * 0.1) & (vs < 0.7 * 0.1)
    slope = np.polyfit(ts[mid], vs[mid], 1)[0]
    assert abs(slope - 0.5) <= ACCEL_RTOL * 0.5, f"ramp slope {slope:.3f} m/s², asked 0.5"


def test_stop_decelerates_to_rest(world: SimWorld) -> None:
    b = fresh(world)
    with b:
        for _ in range(100):
            b.send(np.array([0.05, 0.0, 0.0, 0.0, 0.0, 0.0]), 2.0)
            b.wait_period()
        assert b.read().tcp_twist[0] > 0.04
        b.stop()
        for _ in range(30):  # 10 m/s² from 0.05 m/s: 5 ms, plus latency and the lag
            b.wait_period()
        assert np.linalg.norm(b.read().tcp_twist[:3]) < STOP_SPEED_ATOL


def test_send_clips_speed_and_ignores_before_connect(world: SimWorld) -> None:
    b = fresh(world)
    assert np.all(b.send(np.array([0.1, 0, 0, 0, 0, 0]), 1.0) == 0.0), (
        "before connect nothing is sent"
    )
    with b:
        sent = b.send(np.array([3.0, 4.0, 0.0, 0.0, 0.0, 0.0]), 1.0)
        assert np.linalg.norm(sent[:3]) == pytest.approx(ServoConfig().max_linear_speed)
        with pytest.raises(ParameterError, match="shape"):
            b.send(np.zeros(5), 1.0)


def test_rotation_command_rotates_the_tcp(world: SimWorld) -> None:
    b = fresh(world, FAST_SERVO)
    with b:
        w_cmd = np.array([0.0, 0.0, 0.0, 0.0, 0.0, 0.2])
        for _ in range(50):
            b.send(w_cmd, 1e3)
            b.wait_period()
        r = b.read()
    np.testing.assert_allclose(r.tcp_twist, w_cmd, atol=2e-3)


def test_protective_stop_latches_a_fault(world: SimWorld) -> None:
    b = fresh(world)
    # a strong elbow spasm while the robot holds: the joint servo saturates
    world.set_behaviour(Spasm(t_start=0.0, torque=400.0, joint="elbow_flexion", rise_time=0.0))
    with b:
        for _ in range(200):
            b.wait_period()
            if b.read().fault:
                break
        r = b.read()
        assert r.fault, "a 400 N m spasm should trip the emulated protective stop"
        assert np.all(b.send(np.array([0.01, 0, 0, 0, 0, 0]), 1.0) == 0.0), (
            "no motion after a fault"
        )
    b.reset()
    assert b.read().fault == ""


def test_is_a_backend(world: SimWorld) -> None:
    assert isinstance(fresh(world), Backend)
    with pytest.raises(ParameterError, match="period"):
        MujocoUR5eBackend(world, servo=ServoConfig(period=0.004))


def test_a_world_reset_behind_the_backend_is_followed(world: SimWorld) -> None:
    b = fresh(world)
    with b:
        for _ in range(100):
            b.send(np.array([0.05, 0.0, 0.0, 0.0, 0.0, 0.0]), 2.0)
            b.wait_period()
        world.reset()  # e.g. the next repetition's start, without backend.reset()
        p0 = b.read().tcp_position
        for _ in range(50):
            b.wait_period()
        r = b.read()
    assert r.fault == ""
    np.testing.assert_allclose(r.tcp_position, p0, atol=1e-4)  # holds the new pose
    np.testing.assert_allclose(r.wrench, 0.0, atol=0.5)


def test_admittance_on_the_raw_reading_is_smooth(world: SimWorld) -> None:
    """The paper's orthogonal admittance v = A f fed straight from the 500 Hz reading: the
    patient's push moves the TCP at A·F without step-to-step force jitter (the sensor averages
    the physics sub-steps)."""
    from rehablfd.sim.behaviours import OrthogonalPush

    a_stiff = 0.002  # [m/(N s)], twice the paper's
    push = 30.0
    b = fresh(world, noise=FtNoise.ideal())
    world.set_behaviour(
        OrthogonalPush(push, direction_world=(1.0, 0.0, 0.0), t_start=0.1, rise_time=0.2)
    )
    forces, speeds = [], []
    with b:
        for _ in range(1000):
            r = b.read()
            assert r.fault == "", r.fault
            forces.append(r.wrench[:3].copy())
            speeds.append(r.tcp_twist[:3].copy())
            b.send(np.concatenate((a_stiff * r.wrench[:3], np.zeros(3))), 2.0)
            b.wait_period()
    world.set_behaviour(Relaxed())
    f, v = np.array(forces), np.array(speeds)
    jitter = np.abs(np.diff(f[200:], axis=0)).max()
    assert jitter < JITTER_N, f"step-to-step force change {jitter:.2f} N"
    x_base = world.T_world_base[:3, :3].T @ np.array([1.0, 0.0, 0.0])
    # steady state: the arm's springs take a little of the push as the hand moves
    assert v[-1] @ x_base == pytest.approx(a_stiff * (f[-1] @ x_base), rel=0.05)
    assert f[-1] @ x_base > 0.8 * push
