"""The three MuJoCo scenes render as they did before they shared one builder (:mod:`rehablfd.sim.mjcf`).

tests/data/render_reference.npz holds 128x96 renders of the therapist's scene, the wrist camera's
scene (with its depth noise) and the robot's world, made by scripts/make_render_reference.py before
the change (issue 18); the same script renders them now. Exact equality is not asked: the old scenes
were MJCF text with their numbers printed to 6 or 9 digits, the builder passes them unrounded, and
another OpenGL implementation antialiases edges differently.
"""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest

from rehablfd.errors import MissingDependencyError

pytestmark = pytest.mark.sim

ROOT = Path(__file__).resolve().parents[2]
REFERENCE = ROOT / "tests" / "data" / "render_reference.npz"
#: colour: a pixel "differs" when a channel is off by more than this [8-bit levels] ...
PIXEL_LEVEL_TOL = 8
#: ... and at most this share of the pixels may differ; the mean difference over all channels [levels]
PIXEL_SHARE_TOL = 0.005
MEAN_LEVEL_TOL = 0.5
#: depth: a pixel differs when off by more than this [m] (the simulated sensor quantises to 1 mm)
DEPTH_TOL_M = 0.002
DEPTH_SHARE_TOL = 0.005


def _renders() -> dict[str, np.ndarray]:
    spec = importlib.util.spec_from_file_location(
        "make_render_reference", ROOT / "scripts" / "make_render_reference.py"
    )
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    try:
        return module.renders()  # type: ignore[no-any-return]
    except MissingDependencyError as exc:
        pytest.skip(str(exc))


@pytest.fixture(scope="module")
def renders() -> dict[str, np.ndarray]:
    return _renders()


def test_reference_holds_the_three_scenes() -> None:
    ref = np.load(REFERENCE)
    assert {
        "therapist_rgb",
        "therapist_depth",
        "wrist_rgb",
        "wrist_depth",
        "robot_overview_rgb",
        "robot_side_rgb",
    } <= set(ref.files)
    for k in ref.files:
        assert ref[k].std() > 5.0 or k.endswith("depth"), f"{k}: a flat reference image"


@pytest.mark.parametrize(
    "name", ["therapist_rgb", "wrist_rgb", "robot_overview_rgb", "robot_side_rgb"]
)
def test_colour_equals_the_reference(renders: dict[str, np.ndarray], name: str) -> None:
    ref = np.load(REFERENCE)[name].astype(float)
    got = renders[name].astype(float)
    assert got.shape == ref.shape
    diff = np.abs(got - ref)
    share = float(np.mean(diff.max(axis=2) > PIXEL_LEVEL_TOL))
    assert share <= PIXEL_SHARE_TOL, (
        f"{name}: {share:.2%} of the pixels differ by > {PIXEL_LEVEL_TOL} levels"
    )
    assert diff.mean() <= MEAN_LEVEL_TOL, f"{name}: mean difference {diff.mean():.3f} levels"


@pytest.mark.parametrize("name", ["therapist_depth", "wrist_depth"])
def test_depth_equals_the_reference(renders: dict[str, np.ndarray], name: str) -> None:
    ref = np.load(REFERENCE)[name]
    got = renders[name]
    assert got.shape == ref.shape and got.dtype == np.float32
    share = float(np.mean(np.abs(got - ref) > DEPTH_TOL_M))
    assert share <= DEPTH_SHARE_TOL, (
        f"{name}: {share:.2%} of the pixels differ by > {DEPTH_TOL_M * 1e3:.0f} mm"
    )
