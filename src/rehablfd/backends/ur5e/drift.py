"""Force/torque-sensor drift: statistics of the force at rest → re-zero advice or a fault. Pure.

UR users report the e-Series wrist F/T reading drifting by 5–10 N over minutes (temperature,
cable). That is comparable to the controller's 2 N tangential deadband and to the force
corridor: an offset of 2 N alone would push the pace or trip the supervisor. The remedy used
here: between repetitions, with the robot still and the patient relaxed, look at the force for a
short window; its mean is the offset (the patient is not pushing), its spread tells whether the
patient really is at rest.

========================  ========================================================  ======
code                      meaning                                                   unit
========================  ========================================================  ======
``offset``                norm of the mean force over the rest window                N
``spread``                largest per-axis standard deviation of the window's 50 ms  N
                          block means (sensor noise averages out, a moving arm not)
``rate``                  least-squares slope of ``offset`` over time since zeroing  N/s
``deadband``              the controller's tangential deadband                       N
========================  ========================================================  ======

Advice: ``"ok"``; ``"rezero"`` when ``offset > rezero_fraction · deadband`` or when the trend
would cross that line within ``horizon_s``; ``"fault"`` when ``offset > fault_fraction ·
deadband`` (stop: the offset alone would move the robot); ``"not_at_rest"`` when the spread is
too large to tell offset from effort (ask the patient to relax and measure again).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rehablfd.errors import ParameterError

Array = NDArray[np.float64]

ADVICE = ("ok", "rezero", "fault", "not_at_rest")


@dataclass(frozen=True)
class DriftConfig:
    """Thresholds of the drift check.

    Attributes:
        deadband: the controller's tangential force deadband [N].
        rezero_fraction: advise re-zeroing above this fraction of the deadband.
        fault_fraction: report a fault above this fraction of the deadband.
        max_spread: largest per-axis standard deviation [N] of the block means still counted
            as "at rest" (raw samples are noisier: about 1 N per axis on a UR e-Series).
        block_samples: samples per block mean (25 = 50 ms at 500 Hz).
        min_samples: fewest samples in a rest window (50 = 0.1 s at 500 Hz).
        horizon_s: look-ahead [s] of the trend check (about one repetition).
    """

    deadband: float = 2.0
    rezero_fraction: float = 0.5
    fault_fraction: float = 1.0
    max_spread: float = 0.5
    min_samples: int = 50
    horizon_s: float = 60.0
    block_samples: int = 25

    def __post_init__(self) -> None:
        for name in ("deadband", "rezero_fraction", "fault_fraction", "max_spread", "horizon_s"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ParameterError(f"DriftConfig.{name}: expected a finite number > 0, got {v!r}")
        if self.rezero_fraction >= self.fault_fraction:
            raise ParameterError(
                "DriftConfig: rezero_fraction must be below fault_fraction "
                f"({self.rezero_fraction:g} >= {self.fault_fraction:g})"
            )
        if self.block_samples < 1 or self.min_samples < 2 * self.block_samples:
            raise ParameterError(
                f"DriftConfig: min_samples ({self.min_samples}) must hold at least two blocks of "
                f"block_samples ({self.block_samples} >= 1)"
            )


@dataclass(frozen=True)
class RestAssessment:
    """One rest window, judged.

    Attributes:
        mean_force: (3,) mean force over the window [N] (the offset vector).
        offset: its norm [N].
        spread: largest per-axis standard deviation [N].
        n_samples: samples in the window.
        advice: one of :data:`ADVICE`.
        message: one line for the operator.
    """

    mean_force: Array
    offset: float
    spread: float
    n_samples: int
    advice: str
    message: str


def assess_rest(forces: ArrayLike, config: DriftConfig = DriftConfig()) -> RestAssessment:
    """Judge the force offset from samples taken with the robot still and the patient relaxed.

    Args:
        forces: ``(n_samples, 3)`` forces [N] (or ``(n_samples, 6)`` wrenches; torques ignored).
        config: thresholds.

    Returns:
        The assessment; advice ``"not_at_rest"`` wins over the offset checks, because a moving
        arm makes the mean meaningless.

    Raises:
        ParameterError: wrong shape, non-finite values or fewer than ``config.min_samples``.
    """
    arr = np.asarray(forces, dtype=float)
    if arr.ndim != 2 or arr.shape[1] not in (3, 6):
        raise ParameterError(f"rest forces: expected shape (n, 3) or (n, 6), got {arr.shape}")
    if arr.shape[0] < config.min_samples:
        raise ParameterError(
            f"rest forces: {arr.shape[0]} samples, at least {config.min_samples} needed"
        )
    if not np.all(np.isfinite(arr)):
        raise ParameterError("rest forces: contain NaN or inf")
    f = arr[:, :3]
    mean = f.mean(axis=0)
    offset = float(np.linalg.norm(mean))
    n = int(f.shape[0])
    b = config.block_samples
    blocks = f[: (n // b) * b].reshape(-1, b, 3).mean(axis=1)
    spread = float(blocks.std(axis=0).max())
    rezero_at = config.rezero_fraction * config.deadband
    fault_at = config.fault_fraction * config.deadband
    if spread > config.max_spread:
        advice = "not_at_rest"
        message = (
            f"force varies by {spread:.2f} N at rest (limit {config.max_spread:.2f} N): "
            "ask the patient to relax the arm and measure again"
        )
    elif offset > fault_at:
        advice = "fault"
        message = (
            f"force offset at rest {offset:.2f} N exceeds {fault_at:.2f} N: the F/T sensor has "
            "drifted; stop, unload the handle and re-zero"
        )
    elif offset > rezero_at:
        advice = "rezero"
        message = f"force offset at rest {offset:.2f} N above {rezero_at:.2f} N: re-zero now"
    else:
        advice = "ok"
        message = f"force offset at rest {offset:.2f} N (re-zero above {rezero_at:.2f} N)"
    return RestAssessment(mean, offset, spread, n, advice, message)


@dataclass(frozen=True)
class DriftMonitor:
    """The offsets measured since the last zeroing, and their trend. Immutable: each method
    returns a new monitor.

    Attributes:
        config: thresholds.
        stamps: times [s] of the rest windows since the last zeroing.
        offsets: offsets [N] at those times.
    """

    config: DriftConfig = DriftConfig()
    stamps: tuple[float, ...] = ()
    offsets: tuple[float, ...] = ()

    def zeroed(self, stamp: float) -> DriftMonitor:
        """The monitor right after a zeroing at ``stamp`` [s]: offset 0 at that time."""
        return DriftMonitor(self.config, (float(stamp),), (0.0,))

    def update(self, stamp: float, assessment: RestAssessment) -> DriftMonitor:
        """Add a rest window taken at ``stamp`` [s] (windows not at rest are ignored)."""
        if assessment.advice == "not_at_rest":
            return self
        if self.stamps and stamp < self.stamps[-1]:
            raise ParameterError(
                f"drift monitor: stamp {stamp:g} s before the last {self.stamps[-1]:g} s"
            )
        return DriftMonitor(
            self.config, self.stamps + (float(stamp),), self.offsets + (assessment.offset,)
        )

    def rate(self) -> float:
        """Least-squares slope of the offset over time [N/s]; 0 with fewer than two windows or
        when they share one time."""
        if len(self.stamps) < 2:
            return 0.0
        t = np.asarray(self.stamps)
        y = np.asarray(self.offsets)
        dt = t - t.mean()
        denom = float(dt @ dt)
        if denom <= 0.0:
            return 0.0
        return float(dt @ (y - y.mean()) / denom)

    def advice(self) -> str:
        """``"fault"``, ``"rezero"`` or ``"ok"`` from the last offset and the trend: re-zero when
        the last offset plus ``rate · horizon_s`` would cross the re-zero line."""
        if not self.offsets:
            return "ok"
        last = self.offsets[-1]
        cfg = self.config
        if last > cfg.fault_fraction * cfg.deadband:
            return "fault"
        projected = last + max(self.rate(), 0.0) * cfg.horizon_s
        if (
            last > cfg.rezero_fraction * cfg.deadband
            or projected > cfg.rezero_fraction * cfg.deadband
        ):
            return "rezero"
        return "ok"
