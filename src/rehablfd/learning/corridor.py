"""The force corridor over the phase: a lookup table fast enough for the 500 Hz loop.

Built by :meth:`rehablfd.learning.force_model.ForceModel.corridor` from the exact GMR on a
uniform phase grid; :meth:`ForceCorridor.limits` interpolates linearly between grid points in
plain float arithmetic (a few µs, against ~1.6 ms for gmr's ``condition`` + ``to_mvn``).

Outside the tabulated phase range (the phases the model was trained on) the corridor holds its
value at the nearest end: GMR extrapolates a component's regression line without bound, which
would open or close the corridor for no physical reason.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rehablfd.errors import ParameterError

Array = NDArray[np.float64]


@dataclass(frozen=True, eq=False)  # holds arrays: identity equality
class ForceCorridor:
    """``mean(s) ± k σ(s)`` of the expected interaction force [N].

    Parameters
    ----------
    s_min, s_max : phase range of the table (``s_min < s_max``).
    means : (n,) expected force [N] on ``linspace(s_min, s_max, n)``.
    sigmas : (n,) standard deviation [N] on the same grid, > 0.
    k : corridor half-width in standard deviations (``corridor_k``; the paper's 5).
    """

    s_min: float
    s_max: float
    means: Array
    sigmas: Array
    k: float = 5.0
    _table: tuple[list[float], list[float], float, int] = field(
        init=False, repr=False, compare=False
    )

    def __post_init__(self) -> None:
        lo, hi, k = float(self.s_min), float(self.s_max), float(self.k)
        m = np.array(self.means, dtype=float)
        sd = np.array(self.sigmas, dtype=float)
        if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
            raise ParameterError(
                f"force corridor: phase range must satisfy s_min < s_max, got {lo}, {hi}"
            )
        if not (math.isfinite(k) and k > 0.0):
            raise ParameterError(f"force corridor k: must be a finite number > 0, got {self.k!r}")
        if m.ndim != 1 or m.shape != sd.shape or m.shape[0] < 2:
            raise ParameterError(
                f"force corridor: means {m.shape} / sigmas {sd.shape} must be equal (n >= 2,)"
            )
        if not (np.all(np.isfinite(m)) and np.all(np.isfinite(sd)) and np.all(sd > 0.0)):
            raise ParameterError("force corridor: means/sigmas must be finite, sigmas > 0")
        for name, arr in (("means", m), ("sigmas", sd)):
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)
        object.__setattr__(self, "s_min", lo)
        object.__setattr__(self, "s_max", hi)
        object.__setattr__(self, "k", k)
        n = m.shape[0]
        object.__setattr__(self, "_table", (m.tolist(), sd.tolist(), (n - 1) / (hi - lo), n - 2))

    def mean_sigma(self, s: float) -> tuple[float, float]:
        """Expected force [N] and its standard deviation [N] at phase ``s``.

        Never raises (it runs in the control loop): a NaN or infinite phase gives ``(nan, nan)``.
        """
        means, sigmas, inv_h, last = self._table
        x = (s - self.s_min) * inv_h
        if not math.isfinite(x):
            return math.nan, math.nan
        if x <= 0.0:
            return means[0], sigmas[0]
        if x >= last + 1:
            return means[-1], sigmas[-1]
        i = int(x)
        u = x - i
        m0, s0 = means[i], sigmas[i]
        return m0 + u * (means[i + 1] - m0), s0 + u * (sigmas[i + 1] - s0)

    def limits(self, s: float) -> tuple[float, float]:
        """``(lower, upper) = mean ∓ k σ`` [N] at phase ``s``.

        Never raises. A non-finite phase gives the empty corridor ``(inf, -inf)``: every force
        lies outside it, so a broken phase fails safe (the supervisor reacts).
        """
        m, sd = self.mean_sigma(s)
        if math.isnan(m):
            return math.inf, -math.inf
        half = self.k * sd
        return m - half, m + half

    def limits_many(self, phases: ArrayLike) -> tuple[Array, Array]:
        """Vectorised :meth:`limits` (analysis and plots)."""
        s = np.clip(np.asarray(phases, dtype=float), self.s_min, self.s_max)
        grid = np.linspace(self.s_min, self.s_max, self.means.shape[0])
        m = np.interp(s, grid, self.means)
        sd = np.interp(s, grid, self.sigmas)
        return m - self.k * sd, m + self.k * sd

    def with_k(self, k: float) -> ForceCorridor:
        """The same table with another half-width."""
        return ForceCorridor(self.s_min, self.s_max, self.means, self.sigmas, k)

    def to_dict(self) -> dict[str, Any]:
        return {
            "s_min": self.s_min,
            "s_max": self.s_max,
            "k": self.k,
            "means": self.means.tolist(),
            "sigmas": self.sigmas.tolist(),
        }

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> ForceCorridor:
        if not isinstance(data, dict):
            raise ParameterError(f"force corridor: expected an object, got {type(data).__name__}")
        for key in ("s_min", "s_max", "k", "means", "sigmas"):
            if key not in data:
                raise ParameterError(f"force corridor: missing field '{key}'")
        try:
            return cls(
                float(data["s_min"]),
                float(data["s_max"]),
                np.array(data["means"], dtype=float),
                np.array(data["sigmas"], dtype=float),
                float(data["k"]),
            )
        except (TypeError, ValueError) as exc:
            if isinstance(exc, ParameterError):
                raise
            raise ParameterError("force corridor: a numeric field holds a non-number") from None
