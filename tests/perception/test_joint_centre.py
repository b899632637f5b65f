"""The functional GH joint centre's sphere fit (rehablfd.perception.joint_centre): exact and
noisy sweeps recover the centre, ill-posed ones are detected and fall back to the prior."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rehablfd.errors import ParameterError
from rehablfd.perception.joint_centre import (
    JointCentreParams,
    fit_joint_centre,
    from_trunk,
    humerus_spread_deg,
    to_trunk,
)

PARAMS = JointCentreParams()


def _basis(rng: np.random.Generator) -> np.ndarray:
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    return q


def _patch(rng: np.random.Generator, n: int, az_deg: float, el_deg: float) -> np.ndarray:
    """n unit directions on a patch ``az_deg`` wide and ``el_deg`` high about a random axis,
    sampled along a sweep (frames of a motion, not independent draws)."""
    t = np.linspace(0.0, 1.0, n)
    az = np.radians(az_deg) * (t - 0.5)
    el = np.radians(el_deg) * np.sin(2 * np.pi * 2.0 * t) / 2
    local = np.column_stack((np.cos(el) * np.sin(az), np.sin(el), -np.cos(el) * np.cos(az)))
    return local @ _basis(rng).T


@settings(max_examples=40, deadline=None)
@given(
    seed=st.integers(0, 2**31 - 1),
    radius=st.floats(0.22, 0.38),
    az=st.floats(60.0, 120.0),
    el=st.floats(40.0, 80.0),
)
def test_an_exact_sweep_gives_the_sphere_centre(
    seed: int, radius: float, az: float, el: float
) -> None:
    """Exact elbows swept in two directions (60-120 deg by 40-80 deg), the priors off by 3 cm and
    made weak (1 m): the centre and the radius within 0.5 mm (the weak priors' pull)."""
    rng = np.random.default_rng(seed)
    centre = rng.uniform(-0.5, 0.5, 3)
    elbows = centre + radius * _patch(rng, 60, az, el)
    weak = JointCentreParams(sigma_prior_m=1.0, sigma_length_m=1.0)
    fit = fit_joint_centre(elbows, radius + 0.03, centre + 0.03 * _basis(rng)[0], weak, weight=1.0)
    assert fit.sphere_used
    assert np.linalg.norm(fit.centre - centre) < 5e-4
    assert abs(fit.radius_m - radius) < 5e-4


@settings(max_examples=60, deadline=None)
@given(
    seed=st.integers(0, 2**31 - 1),
    radius=st.floats(0.22, 0.38),
    az=st.floats(60.0, 120.0),
    el=st.floats(40.0, 80.0),
    noise_mm=st.floats(0.0, 5.0),
)
def test_a_noisy_sweep_improves_on_the_prior(
    seed: int, radius: float, az: float, el: float, noise_mm: float
) -> None:
    """The same sweeps with up to 5 mm of noise per elbow, the bone length 1 cm off and the
    prior 3 cm off, default spreads: the centre within 20 mm (measured worst 17.8 mm over 3000
    draws; the radial direction trades against the radius, which the bone length holds)."""
    rng = np.random.default_rng(seed)
    centre = rng.uniform(-0.5, 0.5, 3)
    elbows = centre + radius * _patch(rng, 60, az, el) + rng.normal(0.0, noise_mm / 1000, (60, 3))
    prior = centre + 0.03 * _basis(rng)[0]
    fit = fit_joint_centre(
        elbows, radius + 0.01 * rng.choice([-1.0, 1.0]), prior, PARAMS, weight=0.4
    )
    assert fit.sphere_used
    assert np.linalg.norm(fit.centre - centre) < 0.020


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), radius=st.floats(0.22, 0.38), arc=st.floats(60.0, 150.0))
def test_a_planar_arc_fixes_the_centre_in_its_plane_and_leaves_the_normal_to_the_prior(
    seed: int, radius: float, arc: float
) -> None:
    """A great-circle arc (abduction) says nothing along its plane's normal: there the centre is
    the prior's (within 3 mm); in the plane it is the arc's (within 3 mm, exact data, the true
    bone length)."""
    rng = np.random.default_rng(seed)
    centre = rng.uniform(-0.5, 0.5, 3)
    b = _basis(rng)
    a = np.radians(np.linspace(-arc / 2, arc / 2, 60))
    elbows = centre + radius * (np.outer(np.cos(a), b[0]) + np.outer(np.sin(a), b[1]))
    offset = 0.03 * b[2] + 0.02 * b[1]
    fit = fit_joint_centre(elbows, radius, centre + offset, PARAMS, weight=0.4)
    err = fit.centre - centre
    assert fit.sphere_used
    assert abs(err @ b[2] - 0.03) < 0.003  # the prior along the normal
    assert np.hypot(err @ b[0], err @ b[1]) < 0.003  # the arc in its plane
    assert fit.data_sigma_m[-1] > 10 * fit.data_sigma_m[0]  # and says the normal is the weak one


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), wobble=st.floats(0.0, 6.0))
def test_a_humerus_that_barely_moves_is_detected_and_the_prior_kept(
    seed: int, wobble: float
) -> None:
    """Elbow flexion: the humerus within a few degrees of one direction. The sphere is ill-posed
    (spread < 10 deg) and the centre is exactly the prior."""
    rng = np.random.default_rng(seed)
    centre = rng.uniform(-0.5, 0.5, 3)
    elbows = centre + 0.3 * _patch(rng, 60, wobble, wobble / 2) + rng.normal(0, 0.003, (60, 3))
    prior = centre + np.array([0.01, -0.02, 0.015])
    fit = fit_joint_centre(elbows, 0.3, prior, PARAMS, weight=0.4)
    assert fit.spread_deg < PARAMS.min_spread_deg
    assert not fit.sphere_used
    np.testing.assert_array_equal(fit.centre, prior)
    assert np.all(np.isinf(fit.data_sigma_m))


def test_humerus_spread_of_a_planar_arc() -> None:
    """An arc of 30 deg in one plane: spread a / (2 sqrt 3) = 8.7 deg (within 0.1 deg); a point: 0."""
    a = np.radians(np.linspace(-15, 15, 301))
    e = np.column_stack((np.sin(a), np.zeros_like(a), -np.cos(a)))
    assert humerus_spread_deg(e, np.zeros(3)) == pytest.approx(30 / (2 * np.sqrt(3)), abs=0.1)
    assert humerus_spread_deg(np.tile([0.0, 0.0, -0.3], (10, 1)), np.zeros(3)) == pytest.approx(
        0.0, abs=1e-6
    )


def test_nan_elbows_are_skipped() -> None:
    rng = np.random.default_rng(3)
    centre = np.array([0.1, 0.2, 1.5])
    elbows = centre + 0.3 * _patch(rng, 60, 90, 60)
    clean = fit_joint_centre(elbows, 0.3, centre + 0.02, PARAMS, weight=0.4)
    elbows[::7] = np.nan
    holed = fit_joint_centre(elbows, 0.3, centre + 0.02, PARAMS, weight=0.4)
    assert np.linalg.norm(holed.centre - clean.centre) < 1e-3


def test_trunk_frame_round_trip() -> None:
    rng = np.random.default_rng(4)
    rot = np.stack([_basis(rng) for _ in range(5)])
    rot[np.linalg.det(rot) < 0, :, 0] *= -1
    anchor = rng.normal(size=(5, 3))
    c = np.array([0.01, -0.03, 0.02])
    np.testing.assert_allclose(
        to_trunk(from_trunk(c, anchor, rot), anchor, rot), np.tile(c, (5, 1)), atol=1e-12
    )


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"length_m": 0.0}, "upper arm's length"),
        ({"length_m": float("nan")}, "upper arm's length"),
        ({"prior": np.array([0.0, np.nan, 0.0])}, "prior joint centre"),
        ({"weight": 0.0}, "weight"),
    ],
)
def test_bad_inputs_are_one_line_errors(kwargs: dict, match: str) -> None:  # type: ignore[type-arg]
    args = {
        "elbows": np.zeros((5, 3)),
        "length_m": 0.3,
        "prior": np.zeros(3),
        "params": PARAMS,
        **kwargs,
    }
    with pytest.raises(ParameterError, match=match):
        fit_joint_centre(**args)


@pytest.mark.parametrize(
    ("field", "value"),
    [("sigma_radius_m", 0.0), ("sigma_prior_m", -1.0), ("min_spread_deg", 90.0), ("iterations", 0)],
)
def test_bad_params_are_refused(field: str, value: float) -> None:
    with pytest.raises(ParameterError, match=field):
        JointCentreParams(**{field: value})


def _abduction_series(n: int = 60) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(out (n, k, 3), keypoint origin (n, 3), rotations (n, 3, 3)): a trunk 2 m in front of the
    camera (body x = camera x, y = -camera z, z = -camera y), the right elbow abducted 0-90 deg
    about a GH centre 3 cm behind the keypoint origin."""
    from rehablfd.perception.observe import ALL_KEYPOINTS
    from rehablfd.perception.reconstruct.params import kp

    rot = np.tile(np.column_stack(([1.0, 0, 0], [0, 0, -1.0], [0, -1.0, 0])), (n, 1, 1))
    gh = np.array([0.18, -0.3, 2.0])
    out = np.full((n, len(ALL_KEYPOINTS), 3), np.nan)
    out[:, kp("left_shoulder")] = gh + rot[0] @ np.array([-0.36, 0.0, 0.0])
    out[:, kp("left_hip")] = gh + rot[0] @ np.array([-0.28, 0.0, -0.5])
    out[:, kp("right_hip")] = gh + rot[0] @ np.array([-0.08, 0.0, -0.5])
    a = np.radians(np.linspace(0, 90, n))
    out[:, kp("right_elbow")] = (
        gh + (rot[0] @ np.stack((np.sin(a), np.zeros(n), -np.cos(a)))).T * 0.3
    )
    origin = np.tile(gh + rot[0] @ np.array([0.0, 0.03, 0.0]), (n, 1))
    return out, origin, rot


def test_functional_origin_keeps_the_prior_along_the_arcs_normal_and_notes_it() -> None:
    """An abduction in the frontal plane about a centre 3 cm behind the keypoint origin: the
    sphere is used (spread ~26 deg), the origin stays the keypoint's forward (the arc's normal)
    and in the plane it is the arc's, within 3 mm; a note says so."""
    from rehablfd.perception.reconstruct.params import ReconstructParams, kp
    from rehablfd.perception.reconstruct.shoulder import functional_origin

    out, origin, rot = _abduction_series()
    notes: list[str] = []
    centre = functional_origin(
        out, origin, rot, 15.0, ReconstructParams(shoulder="functional"), 8, notes
    )
    err_body = (centre - origin) @ rot[0]  # body axes
    assert np.all(np.abs(err_body) < 0.003)
    np.testing.assert_array_equal(out[:, kp("right_shoulder")], centre)
    assert notes and notes[0].startswith(
        "shoulder: functional joint centre (the elbow's sphere, humerus spread"
    )


def test_functional_origin_without_a_trunk_to_carry_it_is_an_error() -> None:
    """The other shoulder and both hips missing in the first window: a one-line RehabError, not
    an origin from nothing."""
    from rehablfd.errors import RehabError
    from rehablfd.perception.reconstruct.params import ReconstructParams, kp
    from rehablfd.perception.reconstruct.shoulder import functional_origin

    out, origin, rot = _abduction_series()
    for name in ("left_shoulder", "left_hip", "right_hip"):
        out[:5, kp(name)] = np.nan
    with pytest.raises(RehabError, match="no trunk landmark"):
        functional_origin(out, origin, rot, 15.0, ReconstructParams(shoulder="functional"), 8, [])
