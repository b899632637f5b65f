"""The paper's passivity analysis of the orthogonal admittance (§IV-D, eqs. 6-8) as code.

The orthogonal channel, from force to realised velocity, is modelled as a delayed first-order
system (``s`` is the Laplace variable here, not the phase):

    Y(s) = v_o(s) / F_o(s) = A e^{-s τ_d} / (T_c s + 1)                              (eq. 6)

``Re Y(jω) >= 0`` (passivity) holds while the phase lag stays within 90°:

    ∠Y(jω) = -ω τ_d - arctan(ω T_c) >= -π/2                                          (eq. 7)

The lag grows monotonically with ω, so the passive band is ``[0, ω_p]`` with ``ω_p`` the root
of ``ω τ_d + arctan(ω T_c) = π/2`` (34.4 Hz for τ_d = 2 ms, T_c = 10 ms; independent of A).

The acceleration limit adds an amplitude-dependent bound: a sinusoidal force
``F_max sin(2π f t)`` asks for a peak acceleration ``A F_max 2π f``, which must stay within
``a_max``:

    F_max · f <= a_max / (2π A)                                                       (eq. 8)

(318 N·Hz for a_max = 2 m/s², A = 0.001 m/(N s)).

Notation: ``a_stiff`` A [m/(N s)], ``delay`` τ_d [s], ``time_constant`` T_c [s],
``a_max`` [m/s²], ``force`` F_max [N], ``frequency`` f [Hz].
"""

from __future__ import annotations

import math

from scipy.optimize import brentq

from rehablfd.errors import ParameterError

#: the paper's communication latency τ_d [s] and UR5e velocity-loop time constant T_c [s]
PAPER_DELAY = 0.002
PAPER_TIME_CONSTANT = 0.01


def _positive(name: str, value: float) -> float:
    v = float(value)
    if not (math.isfinite(v) and v > 0.0):
        raise ParameterError(f"{name}: must be a finite number > 0, got {value!r}")
    return v


def phase_lag(
    omega: float, delay: float = PAPER_DELAY, time_constant: float = PAPER_TIME_CONSTANT
) -> float:
    """``-∠Y(jω) = ω τ_d + arctan(ω T_c)`` [rad] (eq. 7), for ``ω`` [rad/s] >= 0."""
    return omega * delay + math.atan(omega * time_constant)


def passive_frequency(
    delay: float = PAPER_DELAY, time_constant: float = PAPER_TIME_CONSTANT
) -> float:
    """Highest frequency [Hz] up to which ``Y(jω)`` of eq. 6 is passive (lag <= 90°, eq. 7).

    Independent of the gain A. The root of ``ω τ_d + arctan(ω T_c) = π/2`` lies below
    ``π/(2 τ_d)`` (where the delay alone reaches 90°), which brackets the search.
    """
    tau_d = _positive("delay", delay)
    t_c = float(time_constant)
    if not (math.isfinite(t_c) and t_c >= 0.0):
        raise ParameterError(f"time_constant: must be finite and >= 0, got {time_constant!r}")
    hi = 0.5 * math.pi / tau_d
    omega = brentq(lambda w: phase_lag(w, tau_d, t_c) - 0.5 * math.pi, 0.0, hi, xtol=1e-12)
    return float(omega) / (2.0 * math.pi)


def acceleration_envelope(a_stiff: float = 0.001, a_max: float = 2.0) -> float:
    """``a_max / (2π A)`` [N·Hz]: the largest ``F_max · f`` that does not saturate the
    acceleration limit (eq. 8)."""
    return _positive("a_max", a_max) / (2.0 * math.pi * _positive("a_stiff", a_stiff))


def max_frequency_at_force(force: float, a_stiff: float = 0.001, a_max: float = 2.0) -> float:
    """Highest force frequency [Hz] for a sinusoidal force of amplitude ``force`` [N] (eq. 8)."""
    return acceleration_envelope(a_stiff, a_max) / _positive("force", force)


def max_force_at_frequency(frequency: float, a_stiff: float = 0.001, a_max: float = 2.0) -> float:
    """Largest force amplitude [N] at ``frequency`` [Hz] (eq. 8)."""
    return acceleration_envelope(a_stiff, a_max) / _positive("frequency", frequency)


def is_within_envelope(
    force: float,
    frequency: float,
    a_stiff: float = 0.001,
    a_max: float = 2.0,
    delay: float = PAPER_DELAY,
    time_constant: float = PAPER_TIME_CONSTANT,
) -> bool:
    """Both conditions: ``frequency`` inside the passive band (eq. 7) and ``force · frequency``
    inside the acceleration envelope (eq. 8)."""
    return frequency <= passive_frequency(delay, time_constant) and (
        force * frequency <= acceleration_envelope(a_stiff, a_max)
    )
