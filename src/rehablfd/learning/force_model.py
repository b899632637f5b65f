"""GMM/GMR model of the interaction force over the phase, and the safety corridor.

A Gaussian mixture is fitted on samples ``(s, f)`` of the phase and the interaction force
(magnitude ``(n,)`` or vector ``(n, 3)``) recorded while the robot guides the limb (paper
§III-C). Gaussian Mixture Regression (Calinon 2007; Fabisch, gmr) gives the force expected at
any phase::

    r_k(s)  = π_k N(s; μ_s,k, σ²_s,k) / Σ_j π_j N(s; μ_s,j, σ²_s,j)        (log-sum-exp)
    m_k(s)  = μ_f,k + Σ_fs,k (s − μ_s,k) / σ²_s,k
    C_k     = Σ_ff,k − Σ_fs,k Σ_sf,k / σ²_s,k
    E[f|s]  = Σ_k r_k m_k
    Cov[f|s] = Σ_k r_k (C_k + (m_k − E)(m_k − E)ᵀ)                       (law of total variance)

which is gmr's ``GMM.condition(...).to_mvn()`` written so the variance needs no cancellation.

EM runs on standardised columns (zero mean, unit variance): raw phase-vs-newton data spans
scales a hundred times apart and EM then fits the force badly. The fitted mixture is mapped back
to physical units (``μ = σ_col μ_z + m_col``, ``Σ = D Σ_z D``), so conditioning the stored model
is conditioning the fitted one. The number of components is the BIC minimum in
``1..max_components`` (scikit-learn's EM, ``random_state`` fixed).

The corridor (the paper's ±5σ, ``k = 5``) is tabulated once over the phase so that
:meth:`ForceCorridor.limits` — called every 500 Hz control step — is a table lookup in plain
float arithmetic.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rehablfd.errors import ParameterError
from rehablfd.learning.corridor import ForceCorridor
from rehablfd.learning.gmr_corridor import GmrCorridor

Array = NDArray[np.float64]

MIN_SAMPLES = 30
"""Fewest (phase, force) samples a model may be fitted on."""
MIN_SAMPLES_PER_COMPONENT = 10
MIN_FORCE_STD_N = 1e-6
"""A force whose standard deviation is below this [N] is constant: there is nothing to model."""
REG_COVAR = 1e-6
"""Added to the diagonal of each standardised covariance during EM (scikit-learn's reg_covar)."""


def _check_samples(phases: ArrayLike, forces: ArrayLike) -> tuple[Array, Array]:
    s = np.array(phases, dtype=float)
    f = np.array(forces, dtype=float)
    if s.ndim != 1:
        raise ParameterError(f"force model phases: expected shape (n,), got {s.shape}")
    n = s.shape[0]
    if f.shape not in ((n,), (n, 3)):
        raise ParameterError(
            f"force model forces: expected shape ({n},) or ({n}, 3), got {f.shape}"
        )
    if n < MIN_SAMPLES:
        raise ParameterError(f"force model: needs at least {MIN_SAMPLES} samples, got {n}")
    for name, arr in (("phases", s), ("forces", f)):
        if not np.all(np.isfinite(arr)):
            raise ParameterError(f"force model {name}: contains NaN or inf")
    if np.ptp(s) <= 1e-9:
        raise ParameterError("force model phases: all samples at the same phase")
    f2 = f.reshape(n, -1)
    if np.all(np.std(f2, axis=0) < MIN_FORCE_STD_N):
        raise ParameterError("force model forces: constant force, there is nothing to model")
    return s, f2


@dataclass(frozen=True, eq=False)  # holds arrays: identity equality
class ForceModel:
    """A GMM over ``(s, f)`` in physical units; GMR gives ``f`` given ``s``.

    Parameters
    ----------
    priors : (K,) mixture weights.
    means : (K, 1 + d) component means, phase first, then the force [N] (d = 1 or 3).
    covariances : (K, 1 + d, 1 + d) component covariances.
    phase_range : (s_min, s_max) of the training phases; :meth:`corridor` tabulates over it.
    vector : whether the force is a 3-vector (else a magnitude).
    """

    priors: Array
    means: Array
    covariances: Array
    phase_range: tuple[float, float]
    vector: bool = False

    def __post_init__(self) -> None:
        pri = np.array(self.priors, dtype=float)
        mu = np.array(self.means, dtype=float)
        cov = np.array(self.covariances, dtype=float)
        dim = 4 if self.vector else 2
        k = pri.shape[0] if pri.ndim == 1 else -1
        if k < 1 or mu.shape != (k, dim) or cov.shape != (k, dim, dim):
            raise ParameterError(
                f"force model: priors {pri.shape}, means {mu.shape}, covariances {cov.shape} do not "
                f"describe a mixture over (phase, {'3-D force' if self.vector else 'force'})"
            )
        if not (np.all(np.isfinite(pri)) and np.all(np.isfinite(mu)) and np.all(np.isfinite(cov))):
            raise ParameterError("force model: parameters contain NaN or inf")
        if np.any(pri < 0.0) or abs(pri.sum() - 1.0) > 1e-6:
            raise ParameterError(
                f"force model priors: must be >= 0 and sum to 1, got {pri.sum():.6g}"
            )
        if np.any(np.linalg.eigvalsh(cov) <= 0.0):
            raise ParameterError("force model covariances: not positive definite")
        lo, hi = (float(v) for v in self.phase_range)
        if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
            raise ParameterError(
                f"force model phase_range: expected (min, max), got {self.phase_range}"
            )
        for name, arr in (("priors", pri / pri.sum()), ("means", mu), ("covariances", cov)):
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)
        object.__setattr__(self, "phase_range", (lo, hi))

    @property
    def n_components(self) -> int:
        return int(self.priors.shape[0])

    # ------------------------------------------------------------------ fitting
    @classmethod
    def from_samples(
        cls,
        phases: ArrayLike,
        forces: ArrayLike,
        max_components: int = 6,
        random_state: int = 0,
    ) -> ForceModel:
        """Fit the mixture on standardised samples, components chosen by BIC.

        Parameters
        ----------
        phases : (n,) DMP phase of each sample.
        forces : (n,) force magnitudes [N], or (n, 3) force vectors [N].
        max_components : upper bound of the BIC search (further capped at
            ``n // MIN_SAMPLES_PER_COMPONENT``).
        random_state : seed of EM's initialisation.

        Raises
        ------
        ParameterError
            Fewer than :data:`MIN_SAMPLES` samples, NaN/inf, a constant force, one phase only,
            ``max_components`` < 1.
        """
        from sklearn.mixture import GaussianMixture
        from threadpoolctl import threadpool_limits  # a scikit-learn dependency

        s, f = _check_samples(phases, forces)
        if (
            isinstance(max_components, bool)
            or not isinstance(max_components, int)
            or max_components < 1
        ):
            raise ParameterError(
                f"force model max_components: must be an integer >= 1, got {max_components!r}"
            )
        data = np.column_stack((s, f))
        center, scale = data.mean(axis=0), data.std(axis=0)
        scale = np.where(scale < MIN_FORCE_STD_N, 1.0, scale)  # a constant axis of a 3-D force
        z = (data - center) / scale
        k_max = max(1, min(max_components, data.shape[0] // MIN_SAMPLES_PER_COMPONENT))
        best, best_bic = None, math.inf
        # One thread: EM on a few thousand 2-D points is far faster than the k-means
        # initialisation's thread start-up on a loaded machine (docs/learning.md, "Figures behind
        # the defaults").
        with threadpool_limits(1):
            for k in range(1, k_max + 1):
                gmm = GaussianMixture(
                    k,
                    covariance_type="full",
                    reg_covar=REG_COVAR,
                    random_state=random_state,
                    n_init=1,
                    max_iter=200,
                ).fit(z)
                bic = float(gmm.bic(z))
                if best is None or bic < best_bic:
                    best, best_bic = gmm, bic
        if best is None:  # unreachable: k_max >= 1
            raise ParameterError("force model: no mixture could be fitted")
        means = best.means_ * scale + center
        covs = best.covariances_ * np.outer(scale, scale)[None, :, :]
        return cls(best.weights_, means, covs, (float(s.min()), float(s.max())), f.shape[1] == 3)

    # ------------------------------------------------------------------ regression
    def predict(self, phases: ArrayLike) -> tuple[Array, Array]:
        """Exact GMR at the phases (module docstring).

        Returns
        -------
        mean : (n,) [N] (magnitude model) or (n, 3) [N] (vector model).
        variance : (n,) [N²], or the (n, 3, 3) covariance [N²] for a vector model.
        """
        s = np.atleast_1d(np.asarray(phases, dtype=float))
        if s.ndim != 1 or not np.all(np.isfinite(s)):
            raise ParameterError("force model predict: phases must be a finite (n,) array")
        mu_s, var_s = self.means[:, 0], self.covariances[:, 0, 0]
        cov_fs = self.covariances[:, 1:, 0]  # (K, d)
        d = s[:, None] - mu_s[None, :]  # (n, K)
        log_r = np.log(self.priors)[None, :] - 0.5 * (
            np.log(2.0 * np.pi * var_s)[None, :] + d * d / var_s
        )
        log_r -= log_r.max(axis=1, keepdims=True)
        r = np.exp(log_r)
        r /= r.sum(axis=1, keepdims=True)
        m_k = self.means[None, :, 1:] + (d / var_s)[:, :, None] * cov_fs[None, :, :]  # (n, K, d)
        c_k = (
            self.covariances[:, 1:, 1:]
            - np.einsum("ki,kj->kij", cov_fs, cov_fs) / var_s[:, None, None]
        )
        mean = np.einsum("nk,nki->ni", r, m_k)
        dev = m_k - mean[:, None, :]
        cov = np.einsum("nk,kij->nij", r, c_k) + np.einsum("nk,nki,nkj->nij", r, dev, dev)
        if self.vector:
            return mean, cov
        return mean[:, 0], cov[:, 0, 0]

    def corridor(self, k: float = 5.0, n_table: int = 4097) -> ForceCorridor:
        """The corridor ``mean ± k σ`` tabulated on ``n_table`` phases over :attr:`phase_range`.

        Only for a magnitude model (a vector model has no scalar corridor).
        """
        if self.vector:
            raise ParameterError("force corridor: needs a force-magnitude model, this one is 3-D")
        if isinstance(n_table, bool) or not isinstance(n_table, int) or n_table < 2:
            raise ParameterError(
                f"force corridor n_table: must be an integer >= 2, got {n_table!r}"
            )
        phases = np.linspace(self.phase_range[0], self.phase_range[1], n_table)
        mean, var = self.predict(phases)
        return ForceCorridor(self.phase_range[0], self.phase_range[1], mean, np.sqrt(var), k)

    def exact_corridor(self, k: float = 5.0, min_sigma: float = 0.0) -> GmrCorridor:
        """The corridor ``mean ± k max(σ, min_sigma)`` by exact GMR at every query
        (:mod:`rehablfd.learning.gmr_corridor`): identical to gmr's conditioning, a few µs per query."""
        return GmrCorridor(self, k, min_sigma=min_sigma)

    # ------------------------------------------------------------------ serialisation
    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict (physical units; phase first in every mean and covariance)."""
        return {
            "vector": self.vector,
            "phase_range": list(self.phase_range),
            "priors": self.priors.tolist(),
            "means": self.means.tolist(),
            "covariances": self.covariances.tolist(),
        }

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> ForceModel:
        """Inverse of :meth:`to_dict`; a missing or malformed field raises ParameterError naming it."""
        if not isinstance(data, dict):
            raise ParameterError(f"force model: expected an object, got {type(data).__name__}")
        for key in ("vector", "phase_range", "priors", "means", "covariances"):
            if key not in data:
                raise ParameterError(f"force model: missing field '{key}'")
        if not isinstance(data["vector"], bool):
            raise ParameterError("force model field 'vector': expected true or false")
        try:
            rng = tuple(float(v) for v in data["phase_range"])
            arrays = [
                np.array(data[key], dtype=float) for key in ("priors", "means", "covariances")
            ]
        except (TypeError, ValueError):
            raise ParameterError("force model: a numeric field holds a non-number") from None
        if len(rng) != 2:
            raise ParameterError("force model field 'phase_range': expected [min, max]")
        return cls(arrays[0], arrays[1], arrays[2], (rng[0], rng[1]), data["vector"])
