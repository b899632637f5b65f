"""The exact GMR corridor against gmr's conditioning (the oracle) and its fail-safe edges."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rehablfd.learning.force_model import ForceModel

GMR_RTOL = 1e-9  # issue 2: identical to gmr's conditioning to 1e-9 relative


@pytest.fixture(scope="module")
def model():
    rng = np.random.default_rng(3)
    s = rng.uniform(0.01, 1.0, 1500)
    f = 10.0 + 6.0 * np.sin(2 * np.pi * s) ** 2 + rng.normal(0.0, 0.4 + 0.6 * s, s.shape)
    return ForceModel.from_samples(s, f, max_components=6, random_state=0)


@pytest.fixture(scope="module")
def peer(model):
    gmr = pytest.importorskip("gmr")
    return gmr.GMM(
        model.n_components, priors=model.priors, means=model.means, covariances=model.covariances
    )


@settings(max_examples=200, deadline=None)
@given(st.floats(0.0, 1.0))
def test_identical_to_gmr_inside_the_range(model, peer, x):
    s = model.phase_range[0] + x * (model.phase_range[1] - model.phase_range[0])
    mvn = peer.condition([0], [s]).to_mvn()
    m, sd = model.exact_corridor().mean_sigma(s)
    assert m == pytest.approx(float(mvn.mean[0]), rel=GMR_RTOL)
    assert sd == pytest.approx(math.sqrt(float(mvn.covariance[0, 0])), rel=GMR_RTOL)


def test_limits_k_clamp_and_fail_safe(model):
    c = model.exact_corridor(k=5.0)
    m, sd = c.mean_sigma(0.5)
    assert c.limits(0.5) == pytest.approx((m - 5 * sd, m + 5 * sd))
    assert c.limits(-3.0) == c.limits(model.phase_range[0])  # clamped like the table
    assert c.limits(7.0) == c.limits(model.phase_range[1])
    assert c.limits(float("nan")) == (math.inf, -math.inf)
    assert c.with_k(3.0).limits(0.5) == pytest.approx((m - 3 * sd, m + 3 * sd))
    lo, hi = c.limits_many(np.array([0.3, 0.6]))
    assert lo[0] == pytest.approx(c.limits(0.3)[0], rel=1e-9) and hi[1] == pytest.approx(
        c.limits(0.6)[1], rel=1e-9
    )


def test_sigma_floor(model):
    raw = model.exact_corridor(k=5.0)
    floored = model.exact_corridor(k=5.0, min_sigma=50.0)  # far above any fitted σ
    m, _ = raw.mean_sigma(0.4)
    assert floored.mean_sigma(0.4) == (pytest.approx(m), 50.0)
    assert floored.limits(0.4) == pytest.approx((m - 250.0, m + 250.0))
    with pytest.raises(Exception, match="min_sigma"):
        model.exact_corridor(min_sigma=-1.0)
