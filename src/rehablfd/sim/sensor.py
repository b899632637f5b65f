"""The force/torque sensor as a real one: white noise, a constant bias, optional slow drift.

The simulator provides the true wrench at the TCP (what the patient applies on the robot, tool
weight compensated, averaged over the period's physics sub-steps like a sensor's anti-alias
filter); this module turns it into a reading::

    reading(t) = true(t) − zero + bias + drift·(t − t_zero) + noise,   noise ~ N(0, σ²) per axis

where ``zero`` is captured by :meth:`FtSensorModel.zero` (the real robot's ``zeroFtSensor``):
``zero = true(t_zero) + bias``, so the bias disappears and the drift restarts at every zeroing.
The drift is a linear ramp in a fixed random direction (UR users report 5–10 N over a session).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from rehablfd.errors import ParameterError

Array = NDArray[np.float64]

#: noise samples drawn per generator call (the same stream as one draw per reading, fewer calls)
NOISE_BLOCK = 500


@dataclass(frozen=True)
class FtNoise:
    """Noise model of the wrist F/T reading.

    Attributes
    ----------
    force_std : float
        White-noise standard deviation per force axis [N] (UR5e datasheet: 3.5 N precision
        covers ≈ ±2σ, so ≈ 1.5 N; the default is a filtered reading's 0.8 N).
    torque_std : float
        Per torque axis [N m].
    force_bias : float
        Magnitude of a constant force offset in a random direction [N] (removed by zeroing).
    torque_bias : float
        [N m], likewise.
    force_drift_rate : float
        Slow linear drift of the force after zeroing [N/s], random fixed direction; 0 = off
        (0.01 N/s gives 6 N in 10 min).
    seed : int | None
        Seed of the noise, bias and drift direction; ``None``: the patient's seed.
    """

    force_std: float = 0.8
    torque_std: float = 0.03
    force_bias: float = 3.0
    torque_bias: float = 0.1
    force_drift_rate: float = 0.0
    seed: int | None = None

    def __post_init__(self) -> None:
        for name in ("force_std", "torque_std", "force_bias", "torque_bias", "force_drift_rate"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0.0):
                raise ParameterError(f"FtNoise.{name}: must be finite and >= 0, got {v}")

    @classmethod
    def ideal(cls) -> FtNoise:
        """No noise, bias or drift (for checks against ground truth)."""
        return cls(
            force_std=0.0, torque_std=0.0, force_bias=0.0, torque_bias=0.0, force_drift_rate=0.0
        )


def _unit(rng: np.random.Generator) -> Array:
    v = rng.normal(size=3)
    return v / np.linalg.norm(v)


class FtSensorModel:
    """Stateful reading model; see the module docstring."""

    def __init__(self, noise: FtNoise, seed: int) -> None:
        self.noise = noise
        self._rng = np.random.default_rng(noise.seed if noise.seed is not None else seed)
        self.bias = np.concatenate(
            (noise.force_bias * _unit(self._rng), noise.torque_bias * _unit(self._rng))
        )
        self._drift_dir = _unit(self._rng)
        self._std = np.array([noise.force_std] * 3 + [noise.torque_std] * 3)
        self._noisy = bool(self._std.any())
        self._noise = np.empty((0, 6))
        self._noise_next = 0
        self._zero = np.zeros(6)
        self._offset = self._zero - self.bias  # zero − bias, what read() subtracts
        self._t_zero = 0.0

    def zero(self, true_wrench: Array, t: float) -> None:
        """Capture the zero at time ``t`` [s] from the current true wrench (6,)."""
        self._zero = np.asarray(true_wrench, dtype=float) + self.bias
        self._offset = self._zero - self.bias
        self._t_zero = t

    def read(self, true_wrench: Array, t: float) -> Array:
        """The reading (6,) [N, N m] at time ``t`` for the true wrench (6,)."""
        out = true_wrench - self._offset
        if self.noise.force_drift_rate > 0.0:
            out[:3] += self.noise.force_drift_rate * (t - self._t_zero) * self._drift_dir
        if self._noisy:
            if self._noise_next == len(self._noise):
                self._noise = self._std * self._rng.standard_normal((NOISE_BLOCK, 6))
                self._noise_next = 0
            out += self._noise[self._noise_next]
            self._noise_next += 1
        return out
