"""Quaternion identities, checked against scipy and by hypothesis."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from scipy.spatial.transform import Rotation

from rehablfd.errors import ParameterError
from rehablfd.geometry import frames
from rehablfd.geometry import quaternion as quat

ATOL = 1e-9

vec4 = arrays(np.float64, 4, elements=st.floats(-1.0, 1.0, allow_nan=False)).filter(
    lambda v: np.linalg.norm(v) > 1e-3
)
vec3 = arrays(np.float64, 3, elements=st.floats(-3.0, 3.0, allow_nan=False))


def unit(v):
    return v / np.linalg.norm(v)


@given(vec4, vec4)
def test_product_matches_scipy(a, b):
    qa, qb = unit(a), unit(b)
    ours = quat.to_matrix(quat.multiply(qa, qb))
    ref = (Rotation.from_quat(quat.to_xyzw(qa)) * Rotation.from_quat(quat.to_xyzw(qb))).as_matrix()
    np.testing.assert_allclose(ours, ref, atol=ATOL)


@given(vec4)
def test_exp_log_roundtrip_and_unit(a):
    q = unit(a)
    q = -q if q[0] < 0 else q
    back = quat.exp(quat.log(q))
    assert abs(np.linalg.norm(back) - 1.0) < ATOL
    np.testing.assert_allclose(back, q, atol=1e-8)


@given(vec3)
def test_rotvec_matches_scipy(r):
    ours = quat.to_matrix(quat.from_rotvec(r))
    np.testing.assert_allclose(ours, Rotation.from_rotvec(r).as_matrix(), atol=ATOL)


@given(vec4)
def test_matrix_roundtrip(a):
    q = unit(a)
    back = quat.from_matrix(quat.to_matrix(q))
    assert quat.angle_between(back, q) < 1e-6


@given(vec4, vec4, st.floats(0.0, 1.0))
def test_slerp_stays_on_geodesic(a, b, t):
    qa, qb = unit(a), unit(b)
    qt = quat.slerp(qa, qb, t)
    total = quat.angle_between(qa, qb)
    assert abs(quat.angle_between(qa, qt) + quat.angle_between(qt, qb) - total) < 1e-6


@settings(max_examples=50)
@given(arrays(np.float64, (20, 4), elements=st.floats(-1, 1, allow_nan=False)))
def test_make_continuous(series):
    norms = np.linalg.norm(series, axis=1)
    if np.any(norms < 1e-3):
        return
    qs = series / norms[:, None]
    out = quat.make_continuous(qs)
    assert np.all(np.sum(out[1:] * out[:-1], axis=1) >= 0.0)
    np.testing.assert_allclose(np.abs(np.sum(out * qs, axis=1)), 1.0, atol=ATOL)


def test_check_quaternion_rejects():
    with pytest.raises(ParameterError, match="not a unit"):
        quat.check_quaternion([1.0, 0.1, 0.0, 0.0])
    with pytest.raises(ParameterError, match="NaN"):
        quat.check_quaternion([np.nan, 0, 0, 0])
    with pytest.raises(ParameterError, match="shape"):
        quat.check_quaternion([1.0, 0.0, 0.0])
    np.testing.assert_allclose(quat.check_quaternion([1.0005, 0, 0, 0]), [1, 0, 0, 0])


def test_frame_from_points_and_inverse():
    t = frames.frame_from_points([0, 0, 0], [2, 0, 0], [1, 1, 0])
    np.testing.assert_allclose(t[:3, :3], np.eye(3), atol=ATOL)
    with pytest.raises(ParameterError, match="collinear"):
        frames.frame_from_points([0, 0, 0], [1, 0, 0], [2, 0, 0])
    rng = np.random.default_rng(0)
    q = unit(rng.normal(size=4))
    T = frames.from_pose([0.1, -0.2, 0.3], q)
    np.testing.assert_allclose(frames.invert(T) @ T, np.eye(4), atol=ATOL)
    frames.check_transform(T)
