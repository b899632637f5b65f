"""Conversions at the UR boundary against known values, scipy, and the runtime's converter."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from scipy.spatial.transform import Rotation

from rehablfd.backends.base import RobotReading
from rehablfd.backends.ur5e.conversions import (
    pose_base_from_body,
    pose_body_from_base,
    pose_from_ur,
    twist_base_from_body,
    twist_body_from_base,
    ur_from_pose,
    wrench_body_from_base,
)
from rehablfd.errors import ParameterError
from rehablfd.geometry import frames
from rehablfd.geometry import quaternion as quat

ROT_ATOL = 1e-12
POS_ATOL_M = 1e-12
S = np.sqrt(0.5)


def same_rotation(q1, q2, atol=1e-9):
    return abs(abs(float(np.dot(q1, q2))) - 1.0) < atol


@pytest.mark.parametrize(
    ("rotvec", "matrix"),
    [
        ([0.0, 0.0, 0.0], np.eye(3)),
        ([0.0, 0.0, np.pi / 2], [[0, -1, 0], [1, 0, 0], [0, 0, 1]]),  # 90° about z
        (
            [0.0, np.pi, 0.0],
            [[-1, 0, 0], [0, 1, 0], [0, 0, -1]],
        ),  # tool pointing down (UR home-ish)
        ([np.pi, 0.0, 0.0], [[1, 0, 0], [0, -1, 0], [0, 0, -1]]),
        # 120° about (1, 1, 1)/√3: x→y, y→z, z→x
        ([2 * np.pi / 3 / np.sqrt(3)] * 3, [[0, 0, 1], [1, 0, 0], [0, 1, 0]]),
    ],
)
def test_ur_rotation_vectors_against_known_matrices(rotvec, matrix):
    p, q = pose_from_ur([0.1, 0.2, 0.3, *rotvec])
    np.testing.assert_allclose(p, [0.1, 0.2, 0.3], atol=POS_ATOL_M)
    np.testing.assert_allclose(quat.to_matrix(q), np.asarray(matrix, float), atol=1e-12)


def test_known_quaternion_of_a_quarter_turn():
    _, q = pose_from_ur([0, 0, 0, 0, 0, np.pi / 2])
    assert same_rotation(q, [S, 0, 0, S], ROT_ATOL)


def test_ur_from_pose_gives_plain_floats_and_angle_at_most_pi():
    pose = ur_from_pose([0.4, -0.1, 0.3], [0.0, 0.0, 1.0, 0.0])  # 180° about y
    assert isinstance(pose, list) and all(type(v) is float for v in pose)
    np.testing.assert_allclose(pose[:3], [0.4, -0.1, 0.3])
    assert np.linalg.norm(pose[3:]) == pytest.approx(np.pi)
    np.testing.assert_allclose(np.abs(pose[3:]), [0.0, np.pi, 0.0], atol=1e-12)


def test_shapes_are_validated():
    with pytest.raises(ParameterError, match=r"expected shape \(6,\)"):
        pose_from_ur([0, 0, 0])
    with pytest.raises(ParameterError, match="NaN"):
        pose_from_ur([0, 0, 0, np.nan, 0, 0])


rotvecs = arrays(np.float64, 3, elements=st.floats(-3.0, 3.0, allow_nan=False)).filter(
    lambda v: np.linalg.norm(v) < np.pi - 1e-6
)


@settings(max_examples=60, deadline=None)
@given(rotvecs)
def test_rotvec_matches_scipy_and_round_trips(rv):
    _, q = pose_from_ur([0, 0, 0, *rv])
    ref = Rotation.from_rotvec(rv).as_matrix()
    np.testing.assert_allclose(quat.to_matrix(q), ref, atol=1e-9)
    back = ur_from_pose([0, 0, 0], q)
    np.testing.assert_allclose(back[3:], rv, atol=1e-9)


# -- base ↔ body through the registration ----------------------------------------------------

#: the patient faces the robot's +y: body x (patient's right) = base y, body z = base z
T_BASE_BODY = frames.transform([[0, -1, 0], [1, 0, 0], [0, 0, 1]], [0.5, 0.0, 0.2])


def test_known_values_base_body():
    np.testing.assert_allclose(
        twist_base_from_body(T_BASE_BODY, [1, 0, 0, 0, 0, 1]), [0, 1, 0, 0, 0, 1], atol=1e-15
    )
    np.testing.assert_allclose(
        twist_body_from_base(T_BASE_BODY, [0, 1, 0, 0, 0, 0]), [1, 0, 0, 0, 0, 0], atol=1e-15
    )
    np.testing.assert_allclose(
        wrench_body_from_base(T_BASE_BODY, [0, 0, -9.81, 0, 0, 0]), [0, 0, -9.81, 0, 0, 0]
    )
    # a point 0.3 m to the patient's right of the shoulder is at base (0.5, 0.3, 0.2)
    p_base, q_base = pose_base_from_body(T_BASE_BODY, [0.3, 0, 0], quat.IDENTITY)
    np.testing.assert_allclose(p_base, [0.5, 0.3, 0.2], atol=POS_ATOL_M)
    assert same_rotation(q_base, [S, 0, 0, S])
    p_body, q_body = pose_body_from_base(T_BASE_BODY, p_base, q_base)
    np.testing.assert_allclose(p_body, [0.3, 0, 0], atol=POS_ATOL_M)
    assert same_rotation(q_body, quat.IDENTITY)


def test_the_runtime_converter_agrees_with_these_reference_conversions():
    """rehablfd.runtime converts readings itself; it must agree with this module."""
    runtime = pytest.importorskip("rehablfd.runtime")
    conv = runtime.BodyFrameConverter(T_BASE_BODY)
    q_base = quat.from_rotvec([0.1, -0.2, 0.3])
    wrench = np.array([1.0, 2.0, -3.0, 0.1, 0.0, -0.2])
    reading = RobotReading(1.0, np.array([0.6, 0.1, 0.4]), q_base, np.zeros(6), wrench)
    m = conv.measurement(reading)
    p_ref, q_ref = pose_body_from_base(T_BASE_BODY, reading.tcp_position, q_base)
    np.testing.assert_allclose(m.position, p_ref, atol=1e-12)
    assert same_rotation(m.quaternion, q_ref)
    np.testing.assert_allclose(m.force, wrench_body_from_base(T_BASE_BODY, wrench)[:3], atol=1e-12)
    lin, ang = np.array([0.01, 0.02, 0.0]), np.array([0.0, 0.1, 0.0])
    np.testing.assert_allclose(
        conv.twist_to_base(lin, ang),
        twist_base_from_body(T_BASE_BODY, np.concatenate([lin, ang])),
        atol=1e-15,
    )
