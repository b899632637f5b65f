"""The exact GMR corridor, fast enough for the 500 Hz loop.

:class:`GmrCorridor` answers ``limits(s)`` with the same conditioning as gmr's
``GMM.condition([0], [s]).to_mvn()`` (Calinon 2007; the mixture's moments: mean
``Σ_k h_k m_k(s)``, variance ``Σ_k h_k (c_k + m_k²) − mean²``), not an interpolation.
Speed comes from two things:

1. per-component constants precomputed as plain floats (``log π_k − ½ log 2π σ²_s,k``,
   ``1 / 2σ²_s,k``, the regression slope ``Σ_fs,k / σ²_s,k`` and the conditional variance
   ``Σ_ff,k − Σ²_fs,k / σ²_s,k``), evaluated with the ``math`` module;
2. pruning: the phase range is cut into bins, and in each bin only the components whose
   log-responsibility comes within :data:`PRUNE_NATS` of the dominant one somewhere in the bin
   are evaluated. The others weigh less than ``e^-60 ≈ 1e-26`` relative: nothing at double
   precision.

Responsibilities use the log-sum-exp shift (the largest log-weight subtracted before ``exp``).
Outside the calibrated phase range the phase is clamped to it, as the table corridor does (GMR
would extrapolate a component's regression line without bound). A NaN phase gives the empty
corridor ``(inf, -inf)``: every force lies outside it, so a broken phase fails safe.
"""

from __future__ import annotations

import math
from typing import Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rehablfd.errors import ParameterError

#: default floor of a run-time corridor's σ [N]: a UR5e-class F/T sensor's noise is ≈ 1 N per axis
#: (the simulated one 0.8 N), and a corridor narrower than the noise would reverse on noise
RUNTIME_MIN_SIGMA_N = 0.5

#: components further than this below the dominant log-responsibility are skipped [nats]
PRUNE_NATS = 60.0

_Term = tuple[float, float, float, float, float, float]


class MixtureModel(Protocol):
    """A Gaussian mixture over ``(s, f)``, phase first, as
    :class:`~rehablfd.learning.force_model.ForceModel` holds it (a protocol, so that this module
    does not import the model that builds corridors from it)."""

    @property
    def priors(self) -> NDArray[np.float64]: ...
    @property
    def means(self) -> NDArray[np.float64]: ...
    @property
    def covariances(self) -> NDArray[np.float64]: ...
    @property
    def phase_range(self) -> tuple[float, float]: ...
    @property
    def vector(self) -> bool: ...

    def predict(self, phases: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]: ...


class GmrCorridor:
    """``mean(s) ± k σ(s)`` [N] from exact GMR of a force-magnitude mixture (a
    :class:`~rehablfd.learning.force_model.ForceModel`)."""

    def __init__(
        self, model: MixtureModel, k: float = 5.0, n_bins: int = 256, min_sigma: float = 0.0
    ) -> None:
        if model.vector:
            raise ParameterError("force corridor: needs a force-magnitude model, this one is 3-D")
        if not (math.isfinite(float(k)) and float(k) > 0.0):
            raise ParameterError(f"force corridor k: must be a finite number > 0, got {k!r}")
        if not (math.isfinite(float(min_sigma)) and float(min_sigma) >= 0.0):
            raise ParameterError(
                f"force corridor min_sigma: must be a finite number >= 0 N, got {min_sigma!r}"
            )
        self.model = model
        self.k = float(k)
        #: floor of σ [N]: a corridor narrower than the sensor noise would reverse on noise
        self.min_sigma = float(min_sigma)
        self.s_min, self.s_max = model.phase_range
        pri, mu, cov = model.priors, model.means, model.covariances
        v = cov[:, 0, 0]
        c = cov[:, 1, 0]
        log_norm = np.log(np.maximum(pri, 1e-300)) - 0.5 * np.log(2.0 * math.pi * v)
        terms: list[_Term] = [
            (float(ln), float(ms), float(0.5 / vv), float(mf), float(b), float(cv))
            for ln, ms, vv, mf, b, cv in zip(
                log_norm, mu[:, 0], v, mu[:, 1], c / v, cov[:, 1, 1] - c * c / v
            )
        ]
        self._all = tuple(terms)
        self._inv_h = n_bins / (self.s_max - self.s_min)
        self._last = n_bins - 1
        edges = np.linspace(self.s_min, self.s_max, n_bins + 1)
        bins: list[tuple[_Term, ...]] = []
        for b in range(n_bins):
            ss = np.linspace(edges[b], edges[b + 1], 33)
            logs = log_norm[None, :] - (ss[:, None] - mu[None, :, 0]) ** 2 * (0.5 / v)[None, :]
            gap = logs - logs.max(axis=1, keepdims=True)
            keep = np.flatnonzero(gap.max(axis=0) > -PRUNE_NATS)
            bins.append(tuple(terms[j] for j in keep))
        self._bins = tuple(bins)

    def mean_sigma(self, s: float) -> tuple[float, float]:
        """Expected force [N] and its standard deviation [N] at phase ``s`` (never raises)."""
        if not math.isfinite(s):
            return math.nan, math.nan
        if s < self.s_min:
            s = self.s_min
        elif s > self.s_max:
            s = self.s_max
        i = int((s - self.s_min) * self._inv_h)
        terms = self._bins[min(i, self._last)]
        if len(terms) == 1:
            _, ms, _, mf, b, cv = terms[0]
            return mf + b * (s - ms), max(math.sqrt(cv), self.min_sigma)
        top = -math.inf
        for t in terms:
            d = s - t[1]
            lw = t[0] - d * d * t[2]
            top = max(top, lw)
        tw = tm = tq = 0.0
        for ln, ms, hv, mf, b, cv in terms:
            d = s - ms
            w = math.exp(ln - d * d * hv - top)
            m = mf + b * d
            tw += w
            tm += w * m
            tq += w * (cv + m * m)
        mean = tm / tw
        return mean, max(math.sqrt(max(tq / tw - mean * mean, 0.0)), self.min_sigma)

    def limits(self, s: float) -> tuple[float, float]:
        """``(lower, upper)`` [N] at phase ``s``; a non-finite phase gives ``(inf, -inf)``."""
        m, sd = self.mean_sigma(s)
        if math.isnan(m):
            return math.inf, -math.inf
        half = self.k * sd
        return m - half, m + half

    def limits_many(self, phases: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Vectorised limits (analysis and plots), through the model's exact GMR."""
        s = np.clip(np.asarray(phases, dtype=float), self.s_min, self.s_max)
        m, var = self.model.predict(s)
        sd = np.maximum(np.sqrt(var), self.min_sigma)
        return m - self.k * sd, m + self.k * sd

    def with_k(self, k: float) -> GmrCorridor:
        return GmrCorridor(self.model, k, len(self._bins), self.min_sigma)
