"""Offscreen rendering of the scene (skipped where no OpenGL context can be made; set MUJOCO_GL=egl)."""

from __future__ import annotations

import numpy as np
import pytest

from rehablfd.errors import MissingDependencyError, ParameterError
from rehablfd.sim.render import CAMERAS, SceneRenderer
from rehablfd.sim.world import SimWorld

pytestmark = pytest.mark.sim


def test_named_cameras_render_the_scene(world: SimWorld) -> None:
    try:
        renderer = SceneRenderer(world, width=64, height=48)
    except MissingDependencyError as exc:
        pytest.skip(str(exc))
    with renderer as r:
        for cam in CAMERAS:
            img = r.render(cam)
            assert img.shape == (48, 64, 3) and img.dtype == np.uint8
            assert img.std() > 5.0, f"camera {cam} sees a flat image"
        with pytest.raises(ParameterError, match="camera"):
            r.render("ceiling")
