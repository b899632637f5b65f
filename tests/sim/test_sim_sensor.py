"""The F/T reading: sign and magnitude of a known push after zeroing, torque at the TCP, payload
compensation, noise statistics, bias removal by zeroing, drift, reproducibility."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest
from sim_helpers import fresh_backend, world_force

from rehablfd.backends.mujoco_ur5e import MujocoUR5eBackend
from rehablfd.errors import ParameterError
from rehablfd.sim.behaviours import BehaviourContext, Effect
from rehablfd.sim.sensor import FtNoise
from rehablfd.sim.world import SimWorld

pytestmark = pytest.mark.sim

FORCE_ATOL_N = 0.5  # ideal sensor: reading vs the applied force after settling
TORQUE_ATOL_NM = 0.02
MEAN_ATOL_N = 0.3  # noisy sensor: mean of 500 samples vs the applied force
STD_RTOL = 0.15  # sample std of the noise vs the configured one
DRIFT_RTOL = 0.05
PAYLOAD_ATOL = 0.05  # [N] and [N m]: the handle alone, after compensation


@dataclass(frozen=True)
class ConstWrench:
    """Test behaviour: a constant wrench on the hand, world frame."""

    force: tuple[float, float, float]
    torque: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def effect(self, ctx: BehaviourContext) -> Effect:
        return Effect(hand_force=np.array(self.force), hand_torque=np.array(self.torque))


def settle(b: MujocoUR5eBackend, n: int = 150) -> None:
    for _ in range(n):
        b.wait_period()


@pytest.mark.parametrize(
    "force", [(60.0, 0.0, 0.0), (0.0, -60.0, 0.0), (0.0, 0.0, 60.0), (20.0, 30.0, -40.0)]
)
def test_known_push_reads_with_its_sign_and_magnitude(
    world: SimWorld, force: tuple[float, float, float]
) -> None:
    b = fresh_backend(world)
    with b:
        b.zero_ft_sensor()
        world.set_external_hand_force(force)
        settle(b)
        got = world_force(world, b.read().wrench)
    world.set_external_hand_force(np.zeros(3))
    np.testing.assert_allclose(got, force, atol=FORCE_ATOL_N)


def test_torque_reads_at_the_tcp(world: SimWorld) -> None:
    torque = (0.0, 1.5, -1.0)
    b = fresh_backend(world, ConstWrench((0.0, 0.0, 0.0), torque))
    with b:
        settle(b)
        w = b.read().wrench
    np.testing.assert_allclose(world.T_world_base[:3, :3] @ w[3:], torque, atol=TORQUE_ATOL_NM)
    np.testing.assert_allclose(w[:3], 0.0, atol=FORCE_ATOL_N)


def test_handle_weight_is_compensated_without_the_patient(world: SimWorld) -> None:
    b = fresh_backend(world)
    world.data.eq_active[world.model.equality("grip").id] = 0  # release the wrist
    try:
        for _ in range(250):  # the robot springs back when the arm's weight goes: let it settle
            world.step_period()
        raw = world.tcp_wrench_base()  # not zeroed: only the handle hangs on the sensor
    finally:
        world.data.eq_active[world.model.equality("grip").id] = 1
    np.testing.assert_allclose(raw, 0.0, atol=PAYLOAD_ATOL)
    assert b.period == 0.002


def test_noise_statistics_and_bias_removed_by_zeroing(world: SimWorld) -> None:
    noise = FtNoise(force_std=1.0, torque_std=0.05, force_bias=5.0, torque_bias=0.2, seed=3)
    b = fresh_backend(world, noise=noise)
    with b:
        before = np.array([b.read().wrench for _ in range(1)])
        assert np.linalg.norm(before[0, :3]) > 2.0, "the bias is visible before zeroing"
        b.zero_ft_sensor()
        force = np.array([0.0, 0.0, -40.0])
        world.set_external_hand_force(force)
        settle(b)
        samples = []
        for _ in range(500):
            samples.append(b.read().wrench.copy())
            b.wait_period()
    world.set_external_hand_force(np.zeros(3))
    s = np.array(samples)
    f_world = s[:, :3] @ world.T_world_base[:3, :3].T
    np.testing.assert_allclose(f_world.mean(axis=0), force, atol=MEAN_ATOL_N)
    np.testing.assert_allclose(s[:, :3].std(axis=0), 1.0, rtol=STD_RTOL)
    np.testing.assert_allclose(s[:, 3:].std(axis=0), 0.05, rtol=STD_RTOL)


def test_drift_grows_linearly_after_zeroing(world: SimWorld) -> None:
    rate = 0.5  # [N/s], exaggerated to see it in 2 s
    b = fresh_backend(
        world, noise=FtNoise(force_std=0.0, torque_std=0.0, force_drift_rate=rate, seed=1)
    )
    with b:
        b.zero_ft_sensor()
        for _ in range(1000):
            b.wait_period()
        r = b.read()
    drift = np.linalg.norm(
        r.wrench[:3] - np.array([r.extra[k] for k in ("true_fx", "true_fy", "true_fz")])
    )
    assert drift == pytest.approx(rate * 2.0, rel=DRIFT_RTOL)


def test_readings_carry_ground_truth(world: SimWorld) -> None:
    b = fresh_backend(world, noise=FtNoise())
    with b:
        world.set_external_hand_force((0.0, 0.0, -30.0))
        settle(b)
        r = b.read()
    world.set_external_hand_force(np.zeros(3))
    truth = np.array([r.extra[k] for k in ("true_fx", "true_fy", "true_fz")])
    np.testing.assert_allclose(
        world.T_world_base[:3, :3] @ truth, (0.0, 0.0, -30.0), atol=FORCE_ATOL_N
    )
    assert 0.0 <= r.extra["grip_stretch"] < 2e-3


def test_same_seed_same_noise_other_seed_other_noise(world: SimWorld) -> None:
    def trace(seed: int) -> np.ndarray:
        b = fresh_backend(world, noise=FtNoise(seed=seed))
        with b:
            out = []
            for _ in range(50):
                out.append(b.read().wrench.copy())
                b.wait_period()
        return np.array(out)

    a, again, other = trace(7), trace(7), trace(8)
    np.testing.assert_array_equal(a, again)
    assert not np.allclose(a, other)


@pytest.mark.parametrize(
    "field", ["force_std", "torque_std", "force_bias", "torque_bias", "force_drift_rate"]
)
def test_noise_validation_names_the_field(field: str) -> None:
    with pytest.raises(ParameterError, match=field):
        FtNoise(**{field: -1.0})


def test_block_drawn_noise_is_the_stream_of_one_draw_per_reading() -> None:
    """The sensor draws its noise NOISE_BLOCK readings at a time; the readings equal drawing six
    standard normals per reading from the same seeded generator (across block boundaries)."""
    from rehablfd.sim.sensor import NOISE_BLOCK, FtSensorModel

    noise = FtNoise(force_std=0.8, torque_std=0.03, force_bias=3.0, torque_bias=0.1, seed=11)
    model = FtSensorModel(noise, seed=0)
    model.zero(np.zeros(6), 0.0)
    n = 2 * NOISE_BLOCK + 7
    readings = np.array([model.read(np.zeros(6), 0.002 * k) for k in range(n)])
    rng = np.random.default_rng(11)
    (
        rng.normal(size=3),
        rng.normal(size=3),
        rng.normal(size=3),
    )  # bias (force, torque), drift direction
    std = np.array([0.8] * 3 + [0.03] * 3)
    expected = np.array([std * rng.standard_normal(6) for _ in range(n)])
    np.testing.assert_allclose(readings, expected, rtol=0.0, atol=1e-12)  # [N], [N m]
