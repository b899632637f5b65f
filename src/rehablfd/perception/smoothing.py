"""Zero-phase smoothing of keypoint and pose series from an offline recording.

The paper applies "a power moving-average filter" (§III-A) without defining it. We use the
standard filter of human-movement analysis instead: a low-pass Butterworth filter run forwards and
backwards (``scipy.signal.sosfiltfilt``), so it has **zero phase lag** — a causal moving average
would delay the wrist path by half its window — and a flat pass band. Two passes of a 2nd-order
filter give a 4th-order response, with the cut-off corrected for the double pass (Winter,
*Biomechanics and Motor Control of Human Movement*, 4th ed., 2009, §3.4.4, eq. 3.23:
``f_c,single = f_c / 0.802`` for two passes). The default cut-off is 3 Hz: voluntary
rehabilitation motions carry almost no power above it, and Winter's 6 Hz for limb markers sits at
the Nyquist frequency of a 15 fps recording, where it filters nothing (the figures:
docs/perception.md, "Figures behind the defaults").

Quaternions are smoothed **sign-continuously** (``q`` and ``-q`` made consistent first), component
by component, then re-normalised. For rotations that change little over the filter's support
(≈ 1/f_c) this equals filtering in the tangent space to first order, and it never mixes ``q`` with
``-q``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.signal import butter, sosfiltfilt

from rehablfd.errors import ParameterError
from rehablfd.geometry import quaternion as quat

Array = NDArray[np.float64]

#: Winter (2009) eq. 3.23: cut-off correction for a filter applied forwards and backwards
DOUBLE_PASS_CORRECTION = 0.802


@dataclass(frozen=True)
class SmoothingParams:
    """Zero-phase low-pass filter; ``cutoff_hz <= 0`` disables smoothing."""

    cutoff_hz: float = 3.0
    order: int = 2

    def __post_init__(self) -> None:
        if not np.isfinite(self.cutoff_hz) or self.order < 1:
            raise ParameterError(f"SmoothingParams: invalid {self}")


def lowpass_zero_phase(
    series: Array, fps: float, params: SmoothingParams = SmoothingParams()
) -> Array:
    """Zero-phase Butterworth low-pass of ``series`` (n, ...) sampled at ``fps`` [Hz] along axis 0.

    Returns a new array; NaN input gives NaN output (bridge gaps first). Series too short for the
    filter's padding are padded as much as they allow.
    """
    x = np.array(series, dtype=float)
    if params.cutoff_hz <= 0 or x.shape[0] < 4:
        return x
    if fps <= 0:
        raise ParameterError(f"lowpass_zero_phase: fps must be > 0, got {fps}")
    wn = params.cutoff_hz / DOUBLE_PASS_CORRECTION / (fps / 2.0)
    if wn >= 1.0:
        return x  # cut-off above Nyquist: nothing to remove
    sos = butter(params.order, wn, btype="low", output="sos")
    padlen = min(3 * (2 * len(sos) + 1), x.shape[0] - 1)
    return sosfiltfilt(sos, x, axis=0, padlen=padlen)


def smooth_quaternions(qs: Array, fps: float, params: SmoothingParams = SmoothingParams()) -> Array:
    """Zero-phase low-pass of a w-x-y-z quaternion series (n, 4): sign-continuous, unit output."""
    q = quat.make_continuous(np.asarray(qs, dtype=float))
    f = lowpass_zero_phase(q, fps, params)
    return f / np.linalg.norm(f, axis=1, keepdims=True)
