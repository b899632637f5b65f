"""Mode presets, the pace warning and every rejected parameter."""

from __future__ import annotations

import math

import pytest

from rehablfd.control import (
    ControllerParams,
    ModeParams,
    assisted,
    mode_from_name,
    pace_warning,
    passive,
    resistive,
)
from rehablfd.errors import ParameterError


def test_presets_have_the_papers_values():
    a = assisted()
    assert (a.gamma, a.eps, a.eps_min) == (0.04, 0.001, 0.0001)
    r = resistive()
    assert (r.gamma, r.eps, r.eps_min) == (0.005, 0.0001, 0.0001)
    p = passive(0.3)
    assert (p.gamma, p.eps) == (0.0, 0.3) and 0.0 < p.eps_min <= p.eps


@pytest.mark.parametrize("alpha", [0.0, -0.1, 1.0001, math.nan, math.inf, "fast"])
def test_passive_rejects_alpha_outside_0_1(alpha):
    with pytest.raises(ParameterError, match="alpha"):
        passive(alpha)


def test_passive_accepts_alpha_one_and_tiny():
    assert passive(1.0).eps == 1.0
    assert passive(1e-6).eps_min == 1e-6


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"eps": 0.1, "eps_min": 0.0, "gamma": 0.0}, "eps_min"),
        ({"eps": 0.1, "eps_min": -1e-4, "gamma": 0.0}, "eps_min"),
        ({"eps": 1e-5, "eps_min": 1e-4, "gamma": 0.0}, "eps"),
        ({"eps": 1.5, "eps_min": 1e-4, "gamma": 0.0}, "eps"),
        ({"eps": 0.1, "eps_min": 1e-4, "gamma": -0.01}, "gamma"),
        ({"eps": math.nan, "eps_min": 1e-4, "gamma": 0.0}, "eps"),
        ({"eps": 0.1, "eps_min": 1e-4, "gamma": math.inf}, "gamma"),
        ({"eps": 0.1, "eps_min": 1e-4, "gamma": 0.0, "name": ""}, "name"),
    ],
)
def test_mode_params_rejects(kwargs, field):
    with pytest.raises(ParameterError, match=rf"^{field}:"):
        ModeParams(**kwargs)


@pytest.mark.parametrize(
    ("name", "expected"),
    [
        ("passive", "passive"),
        ("Active-Assisted", "assisted"),
        ("aan", "assisted"),
        ("active_resistive", "resistive"),
        ("resistive", "resistive"),
    ],
)
def test_mode_from_name(name, expected):
    assert mode_from_name(name).name == expected


def test_mode_from_name_overrides():
    assert mode_from_name("passive", alpha=0.2).eps == 0.2
    assert mode_from_name("assisted", gamma=0.02).gamma == 0.02
    with pytest.raises(ParameterError, match="unknown mode"):
        mode_from_name("turbo")
    with pytest.raises(ParameterError, match="alpha"):
        mode_from_name("assisted", alpha=0.5)
    with pytest.raises(ParameterError, match="unknown override"):
        mode_from_name("assisted", speed=2)
    with pytest.raises(ParameterError, match="gamma"):
        mode_from_name("resistive", gamma=-1.0)


def test_papers_assisted_preset_would_exceed_the_demonstration_pace():
    """The paper's own γ = 0.04, ε = 0.001 at f_t,max = 25 N gives κ = 1.001 > 1."""
    a = assisted()
    assert abs(a.peak_kappa(25.0) - 1.001) < 1e-12
    assert abs(a.gamma_limit(25.0) - 0.999 / 25.0) < 1e-15
    message = pace_warning(a, 25.0)
    assert message is not None and "1.001" in message
    assert pace_warning(resistive(), 25.0) is None
    assert pace_warning(passive(1.0), 25.0) is None
    assert any("1.001" in w for w in ControllerParams(mode=a, tau=10.0).warnings())


def test_default_params_are_the_papers():
    p = ControllerParams(mode=assisted(), tau=10.0)
    assert p.a_stiff == (0.001, 0.001, 0.001)
    assert (p.deadband, p.halt_force, p.a_max, p.k_restore) == (2.0, 50.0, 2.0, 0.0)
    assert ControllerParams(mode=assisted(), tau=10.0, a_stiff=0.002).a_stiff == (0.002,) * 3
    assert ControllerParams(mode=assisted(), tau=10.0, a_stiff=[1e-3, 2e-3, 3e-3]).a_stiff == (
        1e-3,
        2e-3,
        3e-3,
    )


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("tau", 0.0),
        ("tau", -1.0),
        ("tau", math.nan),
        ("a_stiff", [0.001, 0.001]),
        ("a_stiff", -0.001),
        ("a_stiff", [0.001, math.nan, 0.001]),
        ("a_stiff", "big"),
        ("a_stiff", 1.0),
        ("deadband", -0.1),
        ("k_restore", -1.0),
        ("k_restore", 1e3),
        ("k_orient", -1.0),
        ("v_max", 0.0),
        ("v_max", 2.0),
        ("w_max", 0.0),
        ("w_max", 4.0),
        ("a_max", 0.0),
        ("a_max", 2.5),
        ("a_max", math.inf),
        ("alpha_max", 0.0),
        ("path_accel_share", 0.0),
        ("path_accel_share", 1.0),
        ("halt_force", 0.0),
        ("halt_force", 50.1),
        ("halt_force", math.nan),
        ("halt_deceleration", 0.0),
        ("stale_after", 0.0),
        ("stale_after", 1.0),
        ("max_dt", 0.0),
        ("tunnel_radius", 0.0),
        ("tunnel_radius", 1.0),
        ("tunnel_angle", 0.0),
        ("tunnel_angle", 4.0),
        ("hysteresis", -1.0),
        ("violation_steps", 0),
        ("violation_steps", 6),
        ("violation_steps", 1.5),
        ("violation_steps", True),
        ("corridor_sides", "lower"),
        ("reverse_kappa", 0.0),
        ("reverse_kappa", 1.5),
        ("reverse_speed", 0.0),
        ("reverse_speed", 0.3),
        ("kappa_max", 0.0),
        ("kappa_max", 1.01),
    ],
)
def test_controller_params_rejects(field, value):
    with pytest.raises(ParameterError, match=rf"^{field}(\[\d\])?:"):
        ControllerParams(**{"mode": assisted(), "tau": 10.0, field: value})


def test_controller_params_rejects_a_mode_that_is_not_a_mode():
    with pytest.raises(ParameterError, match=r"^mode:"):
        ControllerParams(mode="assisted", tau=10.0)  # type: ignore[arg-type]


def test_baseline_above_kappa_max_is_rejected():
    with pytest.raises(ParameterError, match=r"mode\.eps"):
        ControllerParams(mode=passive(0.9), tau=10.0, kappa_max=0.5)


def test_params_are_frozen():
    p = ControllerParams(mode=assisted(), tau=10.0)
    with pytest.raises(AttributeError):
        p.tau = 1.0  # type: ignore[misc]
