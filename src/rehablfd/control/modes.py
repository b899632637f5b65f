"""The three rehabilitation modalities as named, validated parameter sets (paper §III-C-2, §IV-C).

Each modality is a point in the ``(ε, ε_min, γ)`` space of eq. 4,
``τ ṡ = -max(ε_min, ε + γ f_t) s``:

=============  ==================  ===========  ===========  ===========================
preset         paper               ε            ε_min        γ [1/N]
=============  ==================  ===========  ===========  ===========================
``passive``    Passive             α ∈ (0, 1]   min(1e-4, α)  0 (pace independent of force)
``assisted``   Active-Assisted     0.001        0.0001       0.04
``resistive``  Active-Resistive    0.0001       0.0001       0.005
=============  ==================  ===========  ===========  ===========================

"Never faster than the demonstration" (§IV-C-1) means ``κ = max(ε_min, ε + γ f_t) <= 1``; the
paper keeps it by choosing ``γ <= (1 - ε) / f_t,max``. Its own assisted preset gives
``0.001 + 0.04·25 = 1.001`` at ``f_t,max = 25 N``, so the controller does not rely on the
choice: it caps ``κ`` (see :class:`rehablfd.control.params.ControllerParams`), and
:func:`pace_warning` tells the user when a parameter set would need the cap.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any

from rehablfd.errors import ParameterError

#: the paper's estimate of a recovering patient's maximum tangential effort [N] (§IV-C-1)
F_T_MAX_DEFAULT = 25.0
#: passive-mode ε_min: the smallest allowed rate, clipped to α when α is smaller
PASSIVE_EPS_MIN = 1e-4


def _finite(name: str, value: float) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError) as exc:
        raise ParameterError(f"{name}: expected a number, got {value!r}") from exc
    if not math.isfinite(v):
        raise ParameterError(f"{name}: must be finite, got {v}")
    return v


@dataclass(frozen=True)
class ModeParams:
    """One modality of eq. 4.

    Parameters
    ----------
    eps : float
        ε, baseline progression rate, in ``[eps_min, 1]`` (1 = the demonstration's pace).
    eps_min : float
        ε_min > 0, the floor that keeps the phase moving when the patient pauses or resists.
    gamma : float
        γ >= 0 [1/N], sensitivity of the pace to the tangential effort.
    name : str
        Label written to the session log.

    Raises
    ------
    ParameterError
        Naming the field: non-finite values, ``eps_min <= 0``, ``eps < eps_min``, ``eps > 1``,
        ``gamma < 0``, an empty name.
    """

    eps: float
    eps_min: float
    gamma: float
    name: str = "custom"

    def __post_init__(self) -> None:
        eps = _finite("eps", self.eps)
        eps_min = _finite("eps_min", self.eps_min)
        gamma = _finite("gamma", self.gamma)
        if eps_min <= 0.0:
            raise ParameterError(
                f"eps_min: must be > 0 (the phase must never stall), got {eps_min}"
            )
        if eps > 1.0:
            raise ParameterError(
                f"eps: must be <= 1 (a baseline faster than the demonstration), got {eps}"
            )
        if eps < eps_min:
            raise ParameterError(f"eps: must be >= eps_min ({eps_min}), got {eps}")
        if gamma < 0.0:
            raise ParameterError(
                f"gamma: must be >= 0 (effort must not slow progress), got {gamma}"
            )
        if not isinstance(self.name, str) or not self.name.strip():
            raise ParameterError(f"name: expected a non-empty string, got {self.name!r}")
        object.__setattr__(self, "eps", eps)
        object.__setattr__(self, "eps_min", eps_min)
        object.__setattr__(self, "gamma", gamma)

    def peak_kappa(self, f_t_max: float = F_T_MAX_DEFAULT) -> float:
        """``max(ε_min, ε + γ f_t,max)``: the pace factor at the largest expected effort [–]."""
        return max(self.eps_min, self.eps + self.gamma * f_t_max)

    def gamma_limit(self, f_t_max: float = F_T_MAX_DEFAULT, kappa_max: float = 1.0) -> float:
        """Largest γ [1/N] with ``ε + γ f_t,max <= κ_max``; the paper's ``(1 - ε)/f_t,max``."""
        return (kappa_max - self.eps) / f_t_max


def passive(alpha: float = 0.5) -> ModeParams:
    """Passive mode: ``γ = 0``, ``ε = α`` with α ∈ (0, 1] the therapist-set speed (fraction of
    the demonstration's pace)."""
    a = _finite("alpha", alpha)
    if not 0.0 < a <= 1.0:
        raise ParameterError(f"alpha: must be in (0, 1], got {a}")
    return ModeParams(eps=a, eps_min=min(PASSIVE_EPS_MIN, a), gamma=0.0, name="passive")


def assisted() -> ModeParams:
    """Active-assisted mode, the paper's values (§IV-C-1): γ = 0.04, ε = 0.001, ε_min = 0.0001."""
    return ModeParams(eps=0.001, eps_min=0.0001, gamma=0.04, name="assisted")


def resistive() -> ModeParams:
    """Active-resistive mode, the paper's values (§IV-C-2): γ = 0.005, ε = ε_min = 0.0001."""
    return ModeParams(eps=0.0001, eps_min=0.0001, gamma=0.005, name="resistive")


_ALIASES = {
    "passive": "passive",
    "assisted": "assisted",
    "active-assisted": "assisted",
    "active_assisted": "assisted",
    "aan": "assisted",
    "resistive": "resistive",
    "active-resistive": "resistive",
    "active_resistive": "resistive",
}


def mode_from_name(name: str, **overrides: Any) -> ModeParams:
    """A preset by name (``passive``, ``assisted``, ``resistive`` or the paper's long names),
    with fields overridden (``alpha`` for passive; ``eps``, ``eps_min``, ``gamma`` for any).

    Raises
    ------
    ParameterError
        Unknown name, unknown override, or an override out of range.
    """
    key = _ALIASES.get(str(name).strip().lower())
    if key is None:
        raise ParameterError(
            f"mode: unknown mode {name!r}; expected one of passive, assisted, resistive"
        )
    extra = dict(overrides)
    if key == "passive":
        base = passive(extra.pop("alpha", 0.5))
    elif "alpha" in extra:
        raise ParameterError(f"alpha: only the passive mode takes alpha, not {key!r}")
    else:
        base = assisted() if key == "assisted" else resistive()
    unknown = set(extra) - {"eps", "eps_min", "gamma"}
    if unknown:
        raise ParameterError(
            f"mode: unknown override(s) {sorted(unknown)}; expected eps, eps_min, gamma"
        )
    return replace(base, **extra) if extra else base


def pace_warning(
    mode: ModeParams, f_t_max: float = F_T_MAX_DEFAULT, kappa_max: float = 1.0
) -> str | None:
    """A one-line warning when the mode could drive the pace past ``κ_max`` (the demonstration's
    for ``κ_max = 1``) at the effort ``f_t,max`` [N], else ``None``.

    The controller caps ``κ`` regardless; the warning tells the user that above
    ``(κ_max - ε)/γ`` newtons more effort no longer speeds the exercise up.
    """
    peak = mode.peak_kappa(f_t_max)
    if peak <= kappa_max:
        return None
    limit = mode.gamma_limit(f_t_max, kappa_max)
    saturation = (kappa_max - mode.eps) / mode.gamma if mode.gamma > 0 else 0.0
    return (
        f"mode {mode.name!r}: eps + gamma*f_t,max = {mode.eps:g} + {mode.gamma:g}*{f_t_max:g} N = "
        f"{peak:.4g} > {kappa_max:g} (faster than the demonstration); gamma <= {limit:.4g} 1/N "
        f"would respect it. The controller caps the pace, so efforts above {saturation:.3g} N "
        "no longer speed the exercise up."
    )
