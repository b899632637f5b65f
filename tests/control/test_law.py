"""The law's scalar pieces: tangent, decomposition, deadband, admittance, rotation error."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from rehablfd.control import law
from rehablfd.geometry import quaternion as quat

ORTHO_ATOL_N = 1e-9  # [N] f_o · u_t
RECON_ATOL_N = 1e-9  # [N] f_t_raw u_t + f_o - f_ex
ROTVEC_ATOL_RAD = 1e-9
VEL_ATOL = 1e-12  # [m/s]

forces = st.tuples(*[st.floats(-100.0, 100.0, allow_nan=False)] * 3)
directions = st.tuples(*[st.floats(-1.0, 1.0, allow_nan=False)] * 3).filter(
    lambda v: math.sqrt(sum(x * x for x in v)) > 1e-3
)
quats = st.tuples(*[st.floats(-1.0, 1.0, allow_nan=False)] * 4).filter(
    lambda v: math.sqrt(sum(x * x for x in v)) > 1e-3
)


def _unit(v):
    n = math.sqrt(sum(x * x for x in v))
    return tuple(x / n for x in v)


@given(forces, directions, st.floats(0.0, 10.0))
def test_decomposition_is_orthogonal_and_complete(f, d, band):
    u = _unit(d)
    f_t, raw, f_o = law.decompose(f, u, band)
    assert abs(np.dot(f_o, u)) <= ORTHO_ATOL_N * max(1.0, np.linalg.norm(f))
    np.testing.assert_allclose(np.array(u) * raw + np.array(f_o), f, atol=RECON_ATOL_N)
    assert abs(raw - np.dot(f, u)) <= RECON_ATOL_N
    assert abs(f_t) <= abs(raw)


@given(st.floats(-100.0, 100.0), st.floats(0.0, 10.0))
def test_deadband_is_a_continuous_soft_threshold(x, band):
    y = law.deadband(x, band)
    if abs(x) <= band:
        assert y == 0.0
    else:
        assert math.copysign(1.0, y) == math.copysign(1.0, x)
        assert abs(abs(y) - (abs(x) - band)) <= 1e-12


def test_deadband_default_paper_value_removes_two_newtons():
    assert law.deadband(1.99, 2.0) == 0.0
    assert law.deadband(-2.0, 2.0) == 0.0
    assert abs(law.deadband(5.0, 2.0) - 3.0) < 1e-12
    assert abs(law.deadband(-5.0, 2.0) + 3.0) < 1e-12


def test_forward_tangent_points_against_dp_ds():
    u, n = law.forward_tangent((0.0, -2.0, 0.0), (1.0, 0.0, 0.0))
    assert u == (0.0, 1.0, 0.0) and n == 2.0


def test_forward_tangent_keeps_previous_where_the_derivative_vanishes():
    prev = (0.0, 0.0, 1.0)
    u, n = law.forward_tangent((0.0, 0.0, 0.0), prev)
    assert u == prev and n == 0.0


@given(quats, quats)
def test_rotvec_between_matches_geometry(a, b):
    qa, qb = _unit(a), _unit(b)
    ours = law.rotvec_between(qa, qb)
    ref = quat.relative_rotvec(np.array(qa), np.array(qb))
    # near pi the axis sign is ambiguous; compare the rotations instead
    np.testing.assert_allclose(
        quat.to_matrix(quat.from_rotvec(ours)), quat.to_matrix(quat.from_rotvec(ref)), atol=1e-7
    )
    assert np.linalg.norm(ours) <= math.pi + ROTVEC_ATOL_RAD


@given(forces, directions, st.tuples(*[st.floats(0.0, 0.01)] * 3))
def test_wall_velocity_is_orthogonal_to_the_tangent(f, d, a):
    u = _unit(d)
    _, _, f_o = law.decompose(f, u, 2.0)
    v = law.wall_velocity(a, f_o, u)
    assert abs(np.dot(v, u)) <= 1e-12 + 1e-9 * np.linalg.norm(v)


@given(forces, directions)
def test_wall_velocity_is_a_f_o_for_an_isotropic_gain(f, d):
    u = _unit(d)
    _, _, f_o = law.decompose(f, u, 2.0)
    v = law.wall_velocity((0.001, 0.001, 0.001), f_o, u)
    np.testing.assert_allclose(v, 0.001 * np.array(f_o), atol=VEL_ATOL)


@given(forces, forces, st.floats(0.0, 10.0))
def test_rate_limit_bounds_the_change_and_keeps_its_direction(target, prev, limit):
    out, active = law.rate_limit(target, prev, limit)
    change = np.subtract(out, prev)
    assert np.linalg.norm(change) <= limit + 1e-9
    if not active:
        assert out == target
    elif np.linalg.norm(change) > 1e-9:
        want = np.subtract(target, prev)
        cos = np.dot(change, want) / (np.linalg.norm(change) * np.linalg.norm(want))
        assert cos > 1 - 1e-9


@given(forces, st.floats(0.0, 10.0))
def test_clip_norm(v, limit):
    out, _ = law.clip_norm(v, limit)
    assert np.linalg.norm(out) <= limit + 1e-9 or np.linalg.norm(out) == np.linalg.norm(v)


def test_phase_rate_is_eq4():
    kappa = law.progression_factor(10.0, 0.001, 0.0001, 0.04)
    assert abs(kappa - 0.401) < 1e-12
    assert abs(law.phase_rate(kappa, 0.5, 10.0, 1.0) + 0.401 * 0.5 / 10.0) < 1e-15
    # with the DMP's decay explicit, κ = 1 runs from s = 1 to exp(-α_s) in τ
    alpha = law.demonstration_alpha(0.01)
    assert abs(alpha - math.log(100.0)) < 1e-12
    assert abs(law.phase_rate(1.0, 1.0, 5.0, alpha) + alpha / 5.0) < 1e-15
    assert law.progression_factor(-100.0, 0.001, 0.0001, 0.04) == 0.0001
