"""The single-sample joint angles (sim.joint_angles) against the perception module's reference
(perception.limbs.arm_kinematics) on random arm postures, both arms; and the world's use of it."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from rehablfd.perception.limbs import arm_kinematics
from rehablfd.sim.joint_angles import arm_angles_deg
from rehablfd.sim.world import SimWorld

ANGLE_ATOL_DEG = 1e-9
unit = st.lists(st.floats(-1.0, 1.0), min_size=3, max_size=3).filter(
    lambda v: np.linalg.norm(v) > 0.2
)


@settings(max_examples=200, deadline=None)
@given(u=unit, f=unit, thumb=unit, arm=st.sampled_from(["right", "left"]))
def test_fast_angles_equal_the_perception_reference(
    u: list[float], f: list[float], thumb: list[float], arm: str
) -> None:
    s = np.array([0.0, 0.0, 0.0])
    e = s + 0.3 * np.asarray(u) / np.linalg.norm(u)
    w = e + 0.25 * np.asarray(f) / np.linalg.norm(f)
    t = np.asarray(thumb)
    fu = np.asarray(f) / np.linalg.norm(f)
    assume(np.linalg.norm(t - (t @ fu) * fu) > 1e-3)  # a thumb along the forearm is "hand not seen"
    ref = arm_kinematics(s[None], e[None], w[None], (w + 0.02 * t)[None], (w - 0.02 * t)[None], arm)
    fast = arm_angles_deg(s, e, w, t, arm)
    assert list(fast) == list(ref.angles_deg)
    for name, value in fast.items():
        expected = float(ref.angles_deg[name][0])
        if math.isnan(expected):
            assert math.isnan(value), name
        else:  # ±180° are the same angle (atan2 of a signed zero)
            assert abs((value - expected + 180.0) % 360.0 - 180.0) <= ANGLE_ATOL_DEG, (
                name,
                value,
                expected,
            )


def test_world_angles_match_the_reference_on_the_simulated_arm(world: SimWorld) -> None:
    world.reset()
    d, m = world.model, world.data  # m: MjData (site views carry xpos/xmat)
    to_body = np.linalg.inv(world.T_world_body)
    pts = [
        to_body[:3, :3] @ m.site(n).xpos + to_body[:3, 3]
        for n in ("patient/shoulder", "patient/elbow", "patient/wrist")
    ]
    y = to_body[:3, :3] @ m.site("patient/wrist").xmat.reshape(3, 3)[:, 1]
    ref = arm_kinematics(
        *(p[None] for p in pts),
        (pts[2] + 0.02 * y)[None],
        (pts[2] - 0.02 * y)[None],
        world.patient.arm,
    )
    got = world.patient_joint_angles()
    for name in ref.angles_deg:
        assert got[name] == pytest.approx(float(ref.angles_deg[name][0]), abs=1e-9), name
    assert d.nq > 0
