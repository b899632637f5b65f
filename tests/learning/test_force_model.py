"""GMM/GMR force model: gmr as the reference for conditioning; the corridor lookup table."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rehablfd.errors import ParameterError
from rehablfd.learning.corridor import ForceCorridor
from rehablfd.learning.force_model import MIN_SAMPLES, ForceModel

GMR_RTOL = 1e-9  # issue 2: identical to gmr's conditioning to 1e-9 relative
LUT_ATOL_SIGMA = 1e-3  # table interpolation error, in units of the local sigma
MEAN_ATOL_N = 0.5  # GMR mean against the generating function
SIGMA_RTOL = 0.35  # GMR sigma against the generating noise (few components, few samples)


def _samples(n: int = 600, seed: int = 1) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    s = rng.uniform(0.01, 1.0, n)
    f = 12.0 + 5.0 * np.sin(2.0 * np.pi * s) + rng.normal(0.0, 0.5, n)
    return s, f


@pytest.fixture(scope="module")
def model() -> ForceModel:
    return ForceModel.from_samples(*_samples(), max_components=5)


def test_matches_gmr_conditioning(model: ForceModel) -> None:
    gmr = pytest.importorskip("gmr")
    peer = gmr.GMM(
        model.n_components, priors=model.priors, means=model.means, covariances=model.covariances
    )
    phases = np.linspace(-0.1, 1.1, 61)
    mean, var = model.predict(phases)
    for i, s in enumerate(phases):
        mvn = peer.condition([0], [s]).to_mvn()
        assert mean[i] == pytest.approx(mvn.mean[0], rel=GMR_RTOL)
        assert var[i] == pytest.approx(mvn.covariance[0, 0], rel=GMR_RTOL)


def test_vector_model_matches_gmr() -> None:
    gmr = pytest.importorskip("gmr")
    s, f = _samples(400, seed=2)
    rng = np.random.default_rng(5)
    fv = np.column_stack((f, 0.3 * f + rng.normal(0, 0.2, s.shape), rng.normal(0, 1.0, s.shape)))
    model = ForceModel.from_samples(s, fv, max_components=3)
    peer = gmr.GMM(
        model.n_components, priors=model.priors, means=model.means, covariances=model.covariances
    )
    mean, cov = model.predict([0.3, 0.7])
    for i, x in enumerate((0.3, 0.7)):
        mvn = peer.condition([0], [x]).to_mvn()
        np.testing.assert_allclose(mean[i], mvn.mean, rtol=GMR_RTOL)
        np.testing.assert_allclose(cov[i], mvn.covariance, rtol=1e-8, atol=1e-12)
    with pytest.raises(ParameterError, match="magnitude"):
        model.corridor()


def test_fit_recovers_mean_and_sigma(model: ForceModel) -> None:
    s = np.linspace(0.05, 0.95, 50)
    mean, var = model.predict(s)
    assert np.max(np.abs(mean - (12.0 + 5.0 * np.sin(2.0 * np.pi * s)))) <= MEAN_ATOL_N
    assert np.median(np.sqrt(var)) == pytest.approx(0.5, rel=SIGMA_RTOL)


def test_bic_picks_one_component_for_one_gaussian() -> None:
    rng = np.random.default_rng(0)
    s = rng.normal(0.5, 0.1, 500)  # jointly Gaussian (phase, force)
    model = ForceModel.from_samples(s, 10.0 + 2.0 * s + rng.normal(0, 0.5, 500), max_components=4)
    assert model.n_components == 1


@settings(max_examples=20, deadline=None)
@given(s=st.floats(-0.5, 1.5))
def test_corridor_table_matches_exact_gmr(model: ForceModel, s: float) -> None:
    corridor = model.corridor(k=5.0)
    lo, hi = corridor.limits(s)
    sc = min(max(s, model.phase_range[0]), model.phase_range[1])
    mean, var = model.predict([sc])
    sigma = math.sqrt(var[0])
    assert abs(lo - (mean[0] - 5.0 * sigma)) <= LUT_ATOL_SIGMA * sigma
    assert abs(hi - (mean[0] + 5.0 * sigma)) <= LUT_ATOL_SIGMA * sigma
    m, sd = corridor.mean_sigma(s)
    assert hi - lo == pytest.approx(2.0 * corridor.k * sd)
    assert lo < m < hi


def test_corridor_vectorised_and_k(model: ForceModel) -> None:
    c = model.corridor()
    assert c.k == 5.0
    phases = np.linspace(0.0, 1.0, 33)
    lo, hi = c.limits_many(phases)
    for i, s in enumerate(phases):
        np.testing.assert_allclose((lo[i], hi[i]), c.limits(float(s)), rtol=1e-12)
    narrow = c.with_k(2.0)
    assert narrow.limits(0.5)[1] < c.limits(0.5)[1]


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_corridor_fails_safe_on_a_broken_phase(model: ForceModel, bad: float) -> None:
    lo, hi = model.corridor().limits(bad)
    assert lo == math.inf and hi == -math.inf  # empty: every force is outside


@pytest.mark.parametrize(
    ("phases", "forces", "message"),
    [
        (np.linspace(0, 1, MIN_SAMPLES - 1), np.ones(MIN_SAMPLES - 1), "at least"),
        (np.linspace(0, 1, 100), np.full(100, 7.0), "constant force"),
        (np.linspace(0, 1, 100), np.r_[np.nan, np.ones(99)], "NaN"),
        (np.full(100, 0.5), np.linspace(0, 1, 100), "same phase"),
        (np.linspace(0, 1, 100), np.ones((100, 2)), "shape"),
    ],
)
def test_bad_samples_rejected(phases: np.ndarray, forces: np.ndarray, message: str) -> None:
    with pytest.raises(ParameterError, match=message):
        ForceModel.from_samples(phases, forces)


def test_dict_round_trip(model: ForceModel) -> None:
    again = ForceModel.from_dict(model.to_dict())
    np.testing.assert_array_equal(again.means, model.means)
    c = model.corridor()
    c2 = ForceCorridor.from_dict(c.to_dict())
    assert c2.limits(0.4) == c.limits(0.4)
    broken = model.to_dict()
    del broken["covariances"]
    with pytest.raises(ParameterError, match="covariances"):
        ForceModel.from_dict(broken)
    broken = model.to_dict()
    broken["priors"] = [0.5] * model.n_components + [0.5]
    with pytest.raises(ParameterError, match="do not describe"):
        ForceModel.from_dict(broken)


def test_caller_arrays_untouched() -> None:
    s, f = _samples(200)
    s0, f0 = s.copy(), f.copy()
    ForceModel.from_samples(s, f, max_components=2)
    np.testing.assert_array_equal(s, s0)
    np.testing.assert_array_equal(f, f0)
