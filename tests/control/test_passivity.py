"""The paper's passivity figures (§IV-D): 34.4 Hz and 318 N·Hz, and the numbers it derives."""

from __future__ import annotations

import math

import pytest

from rehablfd.control import passivity
from rehablfd.errors import ParameterError

HZ_ATOL = 0.05  # [Hz] the paper quotes 34.4 Hz
ENVELOPE_ATOL = 0.5  # [N Hz] the paper quotes 318 N·Hz
WALL_ATOL = 1e-9  # [m/s] commanded orthogonal velocity vs A f_o


def test_passive_band_is_34_4_hz_for_the_papers_delay_and_time_constant():
    f = passivity.passive_frequency(delay=0.002, time_constant=0.01)
    assert abs(f - 34.4) < HZ_ATOL
    # at that frequency the lag is exactly 90 degrees
    assert abs(passivity.phase_lag(2 * math.pi * f) - math.pi / 2) < 1e-9


def test_the_passive_band_shrinks_with_more_delay_and_is_pi_over_2_tau_without_inner_loop():
    assert passivity.passive_frequency(0.004, 0.01) < passivity.passive_frequency(0.002, 0.01)
    assert abs(passivity.passive_frequency(0.002, 0.0) - 1 / (4 * 0.002)) < 1e-6


def test_acceleration_envelope_is_318_n_hz():
    assert abs(passivity.acceleration_envelope(a_stiff=0.001, a_max=2.0) - 318.0) < ENVELOPE_ATOL


def test_papers_derived_bounds():
    """40 N allows ~8 Hz; 18 Hz tremor allows ~17 N (the paper's §IV-D)."""
    assert 7.9 < passivity.max_frequency_at_force(40.0) < 8.0
    assert 17.0 < passivity.max_force_at_frequency(18.0) < 18.0
    assert passivity.is_within_envelope(40.0, 4.0)  # voluntary motion
    assert passivity.is_within_envelope(15.0, 18.0)  # tremor
    assert not passivity.is_within_envelope(40.0, 10.0)
    assert not passivity.is_within_envelope(1.0, 40.0)  # beyond the passive band


@pytest.mark.parametrize("bad", [0.0, -1.0, math.nan, math.inf])
def test_rejects_non_positive_inputs(bad):
    with pytest.raises(ParameterError):
        passivity.acceleration_envelope(a_stiff=bad)
    with pytest.raises(ParameterError):
        passivity.passive_frequency(delay=bad)


def _wall_tracking_error(force_n: float, freq_hz: float) -> float:
    """Largest |commanded orthogonal velocity - A f_o(t)| [m/s] over 1 s of a sinusoidal
    orthogonal force on a steady pace (the first 0.5 s, the start ramp, is not counted)."""
    import numpy as np
    from control_helpers import DT, closed_loop, line_path, tangential

    from rehablfd.control import ControllerParams, passive

    params = ControllerParams(mode=passive(0.2), tau=20.0, tunnel_radius=0.5)
    start = 250

    def force(k, state, robot):
        fy = force_n * np.sin(2 * np.pi * freq_hz * (k - start) * DT) if k >= start else 0.0
        return tangential(state, 0.0) + np.array([0.0, fy, 0.0])

    run, _ = closed_loop(line_path(), params, force, start + 500)
    vy = run.linear()[start:, 1]
    want = np.array([0.001 * r.diagnostics.f_o[1] for r in run.results[start:]])
    return float(np.max(np.abs(vy - want)))


@pytest.mark.parametrize(
    ("force_n", "freq_hz", "inside"),
    [
        (40.0, 4.0, True),
        (15.0, 18.0, True),
        (40.0, 7.5, True),
        (40.0, 8.5, False),
        (40.0, 12.0, False),
    ],
)
def test_the_step_reproduces_the_318_n_hz_envelope(force_n, freq_hz, inside):
    """Inside ``F f <= 318 N·Hz`` (40 N at 4 and 7.5 Hz, 15 N at 18 Hz) the step commands
    ``v_wall = A f_o`` exactly; just outside (40 N at 8.5 Hz = 340 N·Hz) the 2 m/s² limit cuts
    it: the paper's boundary, measured on the controller itself."""
    assert (force_n * freq_hz <= passivity.acceleration_envelope()) is inside
    error = _wall_tracking_error(force_n, freq_hz)
    if inside:
        assert error <= WALL_ATOL
    else:
        assert error > 100 * WALL_ATOL
