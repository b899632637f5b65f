"""Straps derived from an exercise's motion (experiments.straps): the library's twelve, the paper's
protocol, invariants of the rule, and ``--strap auto`` on the command line."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rehablfd.errors import ParameterError
from rehablfd.experiments.scenarios import PROTOCOL_HOLDS
from rehablfd.experiments.straps import (
    STILL_DEG,
    straps_for_library,
    straps_for_path,
    straps_from_arm,
)
from rehablfd.patients import library
from rehablfd.patients.arm_model import arm_axes, humerus_rotation

UPPER_ARM = ("shoulder_abduction", "shoulder_flexion")
#: what the rule gives for the library (docs/simulation.md, "Straps")
EXPECTED: dict[str, tuple[str, ...]] = {
    "elbow_flexion": UPPER_ARM,
    "shoulder_rotation": ("shoulder_abduction",),
    "shoulder_abduction": ("elbow_flexion",),
    "shoulder_flexion": ("elbow_flexion",),
    "forward_flexion": ("elbow_flexion",),
    "horizontal_abduction": ("elbow_flexion",),
    "pnf_d1_flexion": (),
    "pnf_d2_flexion": ("elbow_flexion",),
    "forward_reach": (),
    "hand_to_mouth": (),
    "external_rotation_90": ("shoulder_abduction",),
    "elbow_flexion_pronation": UPPER_ARM,
}


def _arm(rows: list[tuple[float, float, float, float, float]]) -> tuple[np.ndarray, np.ndarray]:
    axes = [
        arm_axes(humerus_rotation(p, e, a), np.radians(el), np.radians(pr))
        for p, e, a, el, pr in rows
    ]
    return np.array([x[0] for x in axes]), np.array([x[1] for x in axes])


@pytest.mark.parametrize("name", library.NAMES)
def test_the_library_straps(name: str) -> None:
    assert straps_for_library(name) == EXPECTED[name]


@pytest.mark.parametrize(
    "name",
    [
        "elbow_flexion",
        "shoulder_rotation",
        "shoulder_abduction",
        "forward_flexion",
        "external_rotation_90",
    ],
)
def test_the_wrist_path_gives_the_same_straps_as_the_poses(name: str) -> None:
    """From the motion-capture CSV's path (what `--strap auto` sees), at two limb lengths."""
    for limb in (0.57, 0.52):
        _, p, q = library.wrist_path(name, limb, fps=20.0)
        assert straps_for_path(p, q, limb) == EXPECTED[name], limb


def test_the_papers_protocol_is_derived() -> None:
    """The hand-written table it replaces (docs/experiments.md, experiment 4)."""
    assert PROTOCOL_HOLDS == {
        "elbow_flexion": UPPER_ARM,
        "shoulder_rotation": ("shoulder_abduction",),
        "shoulder_abduction": ("elbow_flexion",),
    }


@settings(max_examples=40, deadline=None)
@given(
    plane=st.floats(-60.0, 60.0),
    elevation=st.floats(5.0, 60.0),
    elbow0=st.floats(5.0, 60.0),
    excursion=st.floats(STILL_DEG + 1.0, 80.0),
)
def test_a_moving_elbow_under_a_still_upper_arm_straps_the_upper_arm(
    plane: float, elevation: float, elbow0: float, excursion: float
) -> None:
    u, f = _arm([(plane, elevation, 0.0, elbow0 + k * excursion / 10.0, 0.0) for k in range(11)])
    assert straps_from_arm(u, f) == UPPER_ARM


@settings(max_examples=40, deadline=None)
@given(
    elevation0=st.floats(5.0, 60.0),
    excursion=st.floats(STILL_DEG + 1.0, 90.0),
    elbow=st.floats(0.0, 25.0),
)
def test_a_moving_shoulder_with_a_straight_elbow_splints_the_elbow_only(
    elevation0: float, excursion: float, elbow: float
) -> None:
    u, f = _arm([(0.0, elevation0 + k * excursion / 10.0, 0.0, elbow, 0.0) for k in range(11)])
    assert straps_from_arm(u, f) == ("elbow_flexion",)


def test_a_bent_still_elbow_is_not_strapped_and_nothing_moving_is() -> None:
    u, f = _arm(
        [(80.0, 20.0 + 6.0 * k, 0.0, 90.0, 0.0) for k in range(11)]
    )  # a reach with the elbow at 90°
    assert straps_from_arm(u, f) == ()


def test_bad_input_is_one_error() -> None:
    with pytest.raises(ParameterError, match="straps"):
        straps_from_arm(np.zeros((1, 3)), np.zeros((1, 3)))
    with pytest.raises(ParameterError, match="straps"):
        straps_for_path(np.zeros((5, 3)), np.zeros((4, 4)), 0.57)


def test_strap_auto_on_the_command_line_resolves_from_the_exercise() -> None:
    from rehablfd.cli import _args
    from rehablfd.learning.dmp import CartesianDMP
    from rehablfd.learning.exercise import Exercise
    from rehablfd.learning.trajectory import Trajectory

    assert _args.strap("auto") == ("auto", None)
    with pytest.raises(ParameterError, match="give it alone"):
        _args.straps([("auto", None), ("elbow_flexion", None)])
    t, p, q = library.wrist_path("shoulder_abduction", 0.57, duration_s=4.0, fps=25.0)
    ex = Exercise(
        "shoulder_abduction",
        CartesianDMP.fit(Trajectory(times=t, positions=p, quaternions=q), 0.57),
        source="synthetic",
    )
    assert _args.resolve_straps({"auto": None}, ex, 0.52) == {
        "elbow_flexion": None
    }  # where it settles
    assert _args.resolve_straps({"shoulder_flexion": 3.0}, ex, 0.52) == {"shoulder_flexion": 3.0}


def test_a_raised_upper_arm_is_strapped_as_demonstrated_a_hanging_one_where_it_settles() -> None:
    from rehablfd.experiments.straps import strap_holds

    _, p, q = library.wrist_path("external_rotation_90", 0.57, fps=20.0)
    holds = strap_holds(p, q, 0.57)
    assert list(holds) == ["shoulder_abduction"] and holds["shoulder_abduction"] == pytest.approx(
        90.0, abs=0.5
    )
    _, p, q = library.wrist_path("elbow_flexion", 0.57, fps=20.0)
    assert strap_holds(p, q, 0.57) == dict.fromkeys(UPPER_ARM)
