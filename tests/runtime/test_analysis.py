"""Metrics against hand-computed values."""

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from rehablfd import analysis

ATOL_M = 1e-9


def test_polyline_length_and_reach_ratio():
    square = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], dtype=float)
    assert analysis.polyline_length(square) == pytest.approx(3.0)
    assert analysis.reach_ratio(square, 0.5, min_step_m=0.0) == pytest.approx(6.0)


def test_jitter_does_not_inflate_length():
    rng = np.random.default_rng(0)
    line = np.column_stack([np.linspace(0, 0.3, 3000), np.zeros(3000), np.zeros(3000)])
    noisy = line + rng.normal(scale=2e-4, size=line.shape)
    assert analysis.polyline_length(noisy, min_step_m=5e-3) == pytest.approx(0.3, rel=0.02)


@given(st.floats(-1, 1), st.floats(-1, 1), st.floats(0.01, 1))
def test_distance_to_segment(x, y, h):
    seg = np.array([[-1.0, 0, 0], [1.0, 0, 0]])
    d = analysis.distances_to_polyline([[x, y, h]], seg)[0]
    assert d == pytest.approx(np.hypot(y, h), abs=1e-9)


def test_distance_to_a_path_that_never_left_its_start():
    """A session halted at once has a one-sample path: distances to that point, not a crash."""
    pts = np.array([[0.0, 0.0, 0.0], [0.0, 0.3, 0.4]])
    assert analysis.distances_to_polyline(pts, [[0.0, 0.0, 0.0]]) == pytest.approx(
        [0.0, 0.5], abs=ATOL_M
    )
    assert analysis.path_rmse(pts, [[0.0, 0.0, 0.0]]) == pytest.approx(np.sqrt(0.125), abs=ATOL_M)
    assert np.all(np.isnan(analysis.distances_to_polyline(pts, np.empty((0, 3)))))


def test_reaction_time_from_log():
    t = np.arange(10) * 0.002
    state = np.array([0, 0, 0, 1, 1, 1, 0, 0, 0, 0], dtype=float)
    f = np.array([1, 1, 9, 9, 9, 1, 1, 1, 1, 1], dtype=float)
    log = {"t": t, "state": state, "f_norm": f, "corridor_hi": np.full(10, 5.0)}
    assert analysis.reaction_times(log) == [pytest.approx(0.002)]
    assert analysis.reversal_count(log) == 1
