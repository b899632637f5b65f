"""The F/T drift check: pure statistics of the force at rest."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rehablfd.backends.ur5e.drift import DriftConfig, DriftMonitor, assess_rest
from rehablfd.errors import ParameterError

N = 200  # samples in a rest window (0.4 s at 500 Hz)
NOISE_N = 0.1  # [N] sensor noise at rest


def window(offset, noise=NOISE_N, seed=0):
    rng = np.random.default_rng(seed)
    return np.asarray(offset, float) + rng.normal(0.0, noise, size=(N, 3))


@pytest.mark.parametrize(
    ("offset", "advice"),
    [
        ([0.2, 0.0, 0.1], "ok"),
        ([0.0, 1.5, 0.0], "rezero"),  # above half of the 2 N deadband
        ([2.0, -1.5, 0.5], "fault"),  # above the deadband itself
    ],
)
def test_advice_from_the_offset(offset, advice):
    a = assess_rest(window(offset))
    assert a.advice == advice, a.message
    assert a.offset == pytest.approx(np.linalg.norm(offset), abs=0.05)
    assert a.n_samples == N


def test_a_patient_who_is_not_relaxed_is_not_mistaken_for_drift():
    t = np.arange(N) * 0.002
    moving = window([3.0, 0, 0]) + np.outer(3.0 * np.sin(2 * np.pi * 1.5 * t), [1.0, 0.5, 0.0])
    a = assess_rest(moving)
    assert a.advice == "not_at_rest"
    assert "relax" in a.message


def test_sensor_noise_alone_counts_as_rest():
    """About 1 N of white noise per axis (UR e-Series wrist sensor) averages out in 50 ms blocks."""
    a = assess_rest(window([0.3, 0, 0], noise=1.0))
    assert a.advice == "ok", a.message


def test_wrenches_are_accepted_and_torques_ignored():
    w = np.concatenate([window([0.1, 0, 0]), np.full((N, 3), 50.0)], axis=1)
    assert assess_rest(w).advice == "ok"


def test_inputs_are_validated():
    with pytest.raises(ParameterError, match="at least 50"):
        assess_rest(np.zeros((10, 3)))
    with pytest.raises(ParameterError, match=r"\(n, 3\)"):
        assess_rest(np.zeros((100, 2)))
    bad = np.zeros((100, 3))
    bad[5, 1] = np.nan
    with pytest.raises(ParameterError, match="NaN"):
        assess_rest(bad)
    with pytest.raises(ParameterError, match="two blocks"):
        DriftConfig(min_samples=40, block_samples=25)
    with pytest.raises(ParameterError, match="rezero_fraction"):
        DriftConfig(rezero_fraction=1.0, fault_fraction=0.5)


def test_the_trend_advises_rezeroing_before_the_offset_matters():
    """Drift of 6 N over 10 min (UR users report 5–10 N over minutes): 0.01 N/s."""
    m = DriftMonitor(DriftConfig(horizon_s=60.0)).zeroed(0.0)
    for t in (30.0, 60.0):
        m = m.update(t, assess_rest(window([0.01 * t, 0, 0], seed=int(t))))
    assert m.offsets[-1] < 1.0, "the offset itself is still below the re-zero line"
    assert m.rate() == pytest.approx(0.01, rel=0.2)
    assert m.advice() == "rezero", "0.6 N now + 0.6 N in the next minute crosses 1 N"


def test_a_steady_small_offset_is_fine_and_windows_not_at_rest_are_ignored():
    m = DriftMonitor().zeroed(0.0)
    for t in (30.0, 60.0, 90.0):
        m = m.update(t, assess_rest(window([0.2, 0, 0], seed=int(t))))
    t = np.arange(N) * 0.002
    moved = window([5.0, 0, 0]) + np.outer(4.0 * np.sin(2 * np.pi * t), [1.0, 0.0, 0.0])
    m = m.update(100.0, assess_rest(moved))  # the patient moved: ignored
    assert len(m.offsets) == 4  # the zeroing + three windows
    assert m.advice() == "ok"
    assert DriftMonitor().advice() == "ok"
    with pytest.raises(ParameterError, match="before the last"):
        m.update(10.0, assess_rest(window([0.2, 0, 0])))


@settings(max_examples=40, deadline=None)
@given(st.floats(-0.5, 0.5), st.floats(0.001, 0.05))
def test_rate_recovers_a_linear_drift(rate, noise):
    m = DriftMonitor().zeroed(0.0)
    t = np.linspace(10.0, 300.0, 8)
    rng = np.random.default_rng(1)
    for ti in t:
        m = DriftMonitor(
            m.config, m.stamps + (float(ti),), m.offsets + (rate * ti + rng.normal(0, noise),)
        )
    assert m.rate() == pytest.approx(rate, abs=0.01)
