"""Force/torque-sensor drift: statistics of the force at rest → re-zero advice or a fault. Pure.

UR users report the e-Series wrist F/T reading drifting by 5–10 N over minutes (temperature,
cable). That is comparable to the controller's 2 N tangential deadband and to the force
corridor: an offset of 2 N alone would push the pace or trip the supervisor. The remedy used
here: between repetitions, back at the pose where the sensor was zeroed, with the robot still and
the patient relaxed, look at the force for a short window; its mean less the mean measured in
that pose right after zeroing is the offset (the patient is not pushing; the relaxed arm's own
load depends on its posture, so only the same pose tells drift from posture), its spread tells
whether the patient really is at rest.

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

    Attributes
    ----------
    deadband : float
        The controller's tangential force deadband [N].
    rezero_fraction : float
        Advise re-zeroing above this fraction of the deadband.
    fault_fraction : float
        Report a fault above this fraction of the deadband.
    max_spread : float
        Largest per-axis standard deviation [N] of the block means still counted as "at rest"
        (raw samples are noisier: about 1 N per axis on a UR e-Series).
    min_samples : int
        Fewest samples in a rest window (50 = 0.1 s at 500 Hz).
    horizon_s : float
        Look-ahead [s] of the trend check (about one repetition).
    trend_floor_fraction : float
        The trend is judged only once the offset is above this fraction of the deadband: below
        it the offset is the rest window's noise and what is left of the posture, and a trend
        drawn from it would re-zero after every short repetition (docs/robot.md, "The rest
        check between repetitions").
    block_samples : int
        Samples per block mean (25 = 50 ms at 500 Hz).
    """

    deadband: float = 2.0
    rezero_fraction: float = 0.5
    fault_fraction: float = 1.0
    max_spread: float = 0.5
    min_samples: int = 50
    horizon_s: float = 60.0
    block_samples: int = 25
    trend_floor_fraction: float = 0.25

    def __post_init__(self) -> None:
        for name in (
            "deadband",
            "rezero_fraction",
            "fault_fraction",
            "max_spread",
            "horizon_s",
            "trend_floor_fraction",
        ):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ParameterError(f"DriftConfig.{name}: expected a finite number > 0, got {v!r}")
        if self.rezero_fraction >= self.fault_fraction:
            raise ParameterError(
                "DriftConfig: rezero_fraction must be below fault_fraction "
                f"({self.rezero_fraction:g} >= {self.fault_fraction:g})"
            )
        if self.trend_floor_fraction >= self.rezero_fraction:
            raise ParameterError(
                "DriftConfig: trend_floor_fraction must be below rezero_fraction "
                f"({self.trend_floor_fraction:g} >= {self.rezero_fraction:g})"
            )
        if self.block_samples < 1 or self.min_samples < 2 * self.block_samples:
            raise ParameterError(
                f"DriftConfig: min_samples ({self.min_samples}) must hold at least two blocks of "
                f"block_samples ({self.block_samples} >= 1)"
            )


@dataclass(frozen=True)
class RestAssessment:
    """One rest window, judged.

    Attributes
    ----------
    mean_force : ndarray (3,)
        The offset vector [N]: the window's mean force less the reference (see
        :func:`assess_rest`).
    offset : float
        Its norm [N].
    spread : float
        Largest per-axis standard deviation of the block means [N].
    n_samples : int
        Samples in the window.
    advice : str
        One of :data:`ADVICE`.
    message : str
        One line for the operator.
    """

    mean_force: Array
    offset: float
    spread: float
    n_samples: int
    advice: str
    message: str


def assess_rest(
    forces: ArrayLike, config: DriftConfig = DriftConfig(), reference: ArrayLike | None = None
) -> RestAssessment:
    """Judge the force offset from samples taken with the robot still and the patient relaxed.

    Parameters
    ----------
    forces : array_like, (n_samples, 3) or (n_samples, 6)
        Forces [N] (or wrenches; the torques are ignored).
    config : DriftConfig
        Thresholds.
    reference : array_like (3,), optional
        The mean force [N] measured in the same posture right after zeroing; the offset is the
        window's mean minus it (None: against 0).

    Returns
    -------
    RestAssessment
        Advice ``"not_at_rest"`` wins over the offset checks, because a moving arm makes the
        mean meaningless.

    Raises
    ------
    ParameterError
        Wrong shape, non-finite values (also in ``reference``) or fewer than
        ``config.min_samples`` samples.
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
    ref = np.zeros(3) if reference is None else np.asarray(reference, dtype=float).reshape(-1)
    if ref.shape != (3,) or not np.all(np.isfinite(ref)):
        raise ParameterError(f"rest reference: expected 3 finite forces [N], got {ref}")
    mean = f.mean(axis=0) - ref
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

    Attributes
    ----------
    config : DriftConfig
        Thresholds.
    stamps : tuple of float
        Times [s] of the rest windows since the last zeroing.
    offsets : tuple of float
        Offsets [N] at those times.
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
        the last offset plus ``rate · horizon_s`` would cross the re-zero line, the trend judged
        only above ``trend_floor_fraction · deadband``."""
        if not self.offsets:
            return "ok"
        last = self.offsets[-1]
        cfg = self.config
        if last > cfg.fault_fraction * cfg.deadband:
            return "fault"
        trend = self.rate() if last > cfg.trend_floor_fraction * cfg.deadband else 0.0
        projected = last + max(trend, 0.0) * cfg.horizon_s
        if (
            last > cfg.rezero_fraction * cfg.deadband
            or projected > cfg.rezero_fraction * cfg.deadband
        ):
            return "rezero"
        return "ok"
