"""Each behaviour's signature at the F/T sensor (robot holding or moving), composition, seeding."""

from __future__ import annotations

import math

import numpy as np
import pytest
from sim_helpers import elbow_twist_base, fresh_backend, world_force

from rehablfd.errors import ParameterError
from rehablfd.sim.behaviours import (
    BehaviourContext,
    During,
    Fatigue,
    OrthogonalPush,
    Relaxed,
    RomBlock,
    Spasm,
    TangentialEffort,
    Tremor,
    bell,
    combine,
    constant,
    ramp,
)
from rehablfd.sim.world import SimWorld

pytestmark = pytest.mark.sim

QUIET_N = 1.0  # [N] the reading with the relaxed patient and the robot still, after zeroing
PUSH_RTOL = 0.01  # a push of F newtons reads as F within 1 %
TREMOR_AMPLITUDE_RTOL = 0.1  # the sensor's sinusoid amplitude vs the applied one, 4–18 Hz
TREMOR_FREQ_ATOL_HZ = 0.5  # FFT bin of 1000 samples at 500 Hz
SPASM_RISE_S = 0.06  # [s] time for the force to reach 90 % of its final value
FREE_MOTION_N = 4.0  # [N] moving the relaxed elbow at 0.5 rad/s (weight, springs, damping)


def forces(world: SimWorld, behaviour, n: int, twist=None) -> np.ndarray:
    """(n, 3) world-frame force readings [N] while the robot holds (or follows ``twist(k)``)."""
    b = fresh_backend(world, behaviour)
    out = []
    with b:
        for k in range(n):
            out.append(world_force(world, b.read().wrench))
            if twist is not None:
                b.send(twist(k), 2.0)
            b.wait_period()
    return np.array(out)


def test_relaxed_is_quiet(world: SimWorld) -> None:
    f = forces(world, Relaxed(), 250)
    assert np.max(np.linalg.norm(f, axis=1)) < QUIET_N


def test_orthogonal_push_of_60_n_reads_as_60_n(world: SimWorld) -> None:
    world.set_behaviour_context((1.0, 0.0, 0.0), 0.3)  # tangent along world x
    push = OrthogonalPush(60.0, direction_world=(1.0, 0.0, 1.0), t_start=0.1, rise_time=0.05)
    f = forces(world, push, 250)
    np.testing.assert_allclose(f[:40], 0.0, atol=QUIET_N)  # before t_start
    final = f[-1]
    assert abs(final[0]) < QUIET_N, "the push is made orthogonal to the tangent"
    assert final[2] >= 60.0 * (1 - PUSH_RTOL) and np.linalg.norm(final) <= 60.0 * (1 + PUSH_RTOL)
    world.set_behaviour_context(np.zeros(3), 0.0)


def test_tangential_effort_follows_the_tangent_and_profile(world: SimWorld) -> None:
    u = np.array([0.0, 0.6, 0.8])
    world.set_behaviour_context(u, 0.5)
    f = forces(world, TangentialEffort(bell(20.0), onset=0.05), 150)
    np.testing.assert_allclose(f[-1], 20.0 * u, atol=20.0 * PUSH_RTOL + 0.2)
    world.set_behaviour_context(np.zeros(3), 0.0)


def test_spasm_is_a_force_step(world: SimWorld) -> None:
    t0, torque = 0.2, 5.0
    f = np.linalg.norm(
        forces(world, Spasm(t_start=t0, torque=torque, joint="elbow_flexion"), 300), axis=1
    )
    i0 = int(t0 / 0.002)
    assert np.max(f[: i0 - 1]) < QUIET_N, "nothing before the spasm"
    final = f[-1]
    lever = world.patient.forearm.length
    assert final > 0.8 * torque / lever, f"spasm of {torque} N m gave only {final:.1f} N"
    i90 = int(np.argmax(f > 0.9 * final))
    assert (i90 - i0) * 0.002 < SPASM_RISE_S, f"rise took {(i90 - i0) * 2} ms"


@pytest.mark.parametrize("freq", [4.0, 10.0, 18.0])
def test_tremor_shows_at_its_frequency_and_amplitude(world: SimWorld, freq: float) -> None:
    amplitude = 5.0
    fx = forces(
        world, Tremor(freq_hz=freq, amplitude=amplitude, direction_world=(1.0, 0.0, 0.0)), 1000
    )[:, 0]
    spectrum = np.abs(np.fft.rfft(fx * np.hanning(len(fx)))) / (len(fx) / 4)
    f_axis = np.fft.rfftfreq(len(fx), 0.002)
    peak = int(np.argmax(spectrum))
    assert abs(f_axis[peak] - freq) <= TREMOR_FREQ_ATOL_HZ
    assert spectrum[peak] == pytest.approx(amplitude, rel=TREMOR_AMPLITUDE_RTOL)


def test_rom_block_is_a_stiff_stop(world: SimWorld) -> None:
    block = RomBlock("elbow_flexion", 100.0, stiffness=200.0)
    b = fresh_backend(world, block)
    angles, mags = [], []
    with b:
        for _ in range(400):
            r = b.read()
            angles.append(world.patient_joint_angles()["elbow_flexion"])
            mags.append(float(np.linalg.norm(r.wrench[:3])))
            if r.fault:
                break
            b.send(elbow_twist_base(world, 0.5), 2.0)
            b.wait_period()
    a, m = np.array(angles), np.array(mags)
    free = (a > 91.0) & (a < 99.0)
    assert free.sum() > 50, "the elbow should move freely up to the stop"
    assert np.max(m[free]) < FREE_MOTION_N, "moving freely below the stop"
    # beyond it the elbow barely moves (the compliant shoulder girdle gives a little) while the
    # force climbs: the robot keeps driving the TCP about the elbow's axis
    assert a.max() < 100.0 + 4.0, f"the stop let the elbow reach {a.max():.1f} deg"
    assert m[-1] > 25.0, f"only {m[-1]:.1f} N against the stop"
    assert m[-1] > 5.0 * np.max(m[free])


def test_elbow_motion_is_seen_in_the_ground_truth_angle(world: SimWorld) -> None:
    b = fresh_backend(world)
    start = world.patient_joint_angles()["elbow_flexion"]
    with b:
        for _ in range(300):
            b.send(elbow_twist_base(world, -0.5), 2.0)  # extend
            b.wait_period()
        moved = world.patient_joint_angles()["elbow_flexion"] - start
        r = b.read()
    # 0.6 s at 0.5 rad/s minus the 4 rad/s² ramp-up (62.5 ms lost on average)
    expected = -math.degrees(0.5 * (0.6 - 0.0625 - 0.002))
    assert moved == pytest.approx(expected, abs=1.5)
    assert r.fault == ""


def test_fatigue_decays_per_repetition(world: SimWorld) -> None:
    u = np.array([1.0, 0.0, 0.0])
    got = []
    for rep in range(4):
        world.set_behaviour_context(u, 0.5, repetition=rep)
        f = forces(
            world,
            Fatigue(TangentialEffort(constant(20.0), onset=0.02), decay_per_repetition=0.2),
            60,
        )
        world.set_behaviour_context(u, 0.5, repetition=rep)
        got.append(f[-1] @ u)
    np.testing.assert_allclose(got, [20.0 * 0.8**r for r in range(4)], atol=0.3)
    world.set_behaviour_context(np.zeros(3), 0.0)


def _ctx(t: float, **kw) -> BehaviourContext:
    from rehablfd.sim.patient import JOINT_NAMES

    base = {
        "u_t_world": np.array([1.0, 0.0, 0.0]),
        "progress": 0.5,
        "repetition": 0,
        "joint_angles": dict.fromkeys(JOINT_NAMES, 0.0),
        "joint_velocities": dict.fromkeys(JOINT_NAMES, 0.0),
        "seed": 0,
    }
    base.update(kw)
    return BehaviourContext(t=t, **base)


def test_combine_and_during_add_and_gate() -> None:
    b = combine(
        TangentialEffort(10.0, onset=0.0),
        During(OrthogonalPush(5.0, (0, 1, 0), rise_time=0.0), 1.0, 2.0),
        Spasm(t_start=0.5, torque=2.0, rise_time=0.0),
    )
    e0, e1 = b.effect(_ctx(0.2)), b.effect(_ctx(1.5))
    np.testing.assert_allclose(e0.hand_force, [10.0, 0.0, 0.0])
    np.testing.assert_allclose(e1.hand_force, [10.0, 5.0, 0.0])
    assert e1.joint_torques == {"elbow_flexion": 2.0}
    assert ramp(0.0, 10.0)(0.25) == 2.5


def test_tremor_is_seeded() -> None:
    a = Tremor(8.0, 2.0).effect(_ctx(0.123, seed=1)).hand_force
    again = Tremor(8.0, 2.0).effect(_ctx(0.123, seed=1)).hand_force
    other = Tremor(8.0, 2.0).effect(_ctx(0.123, seed=2)).hand_force
    own = Tremor(8.0, 2.0, seed=1).effect(_ctx(0.123, seed=99)).hand_force
    np.testing.assert_array_equal(a, again)
    np.testing.assert_array_equal(a, own)
    assert not np.allclose(a, other)


@pytest.mark.parametrize(
    ("make", "field"),
    [
        (lambda: Tremor(freq_hz=2.0), "freq_hz"),
        (lambda: Tremor(freq_hz=30.0), "freq_hz"),
        (lambda: Spasm(0.0, 1.0, joint="knee"), "joint"),
        (lambda: RomBlock("elbow_flexion", 90.0, side="up"), "side"),
        (lambda: Fatigue(Relaxed(), 1.0), "decay_per_repetition"),
        (lambda: OrthogonalPush(direction_world=(0, 0, 0)), "direction_world"),
        (lambda: During(Relaxed(), 2.0, 1.0), "t_end"),
        (lambda: TangentialEffort(float("nan")), "profile"),
        (lambda: combine(Relaxed(), 3), "combine"),
    ],
)
def test_validation_names_the_field(make, field: str) -> None:
    with pytest.raises(ParameterError, match=field):
        make()
