"""Offscreen pictures of the simulated scene (figures, videos of a session).

Headless machines need an OpenGL backend: set ``MUJOCO_GL=egl`` (or ``osmesa``) before MuJoCo
is first imported. The renderer is :mod:`rehablfd.sim.mjcf`'s, as for the camera scenes. The model carries two fixed cameras, ``overview`` and ``side``.

Example::

    with SceneRenderer(world, width=640, height=480) as r:
        frames = []
        for _ in range(n):
            ...                                   # step the backend
            frames.append(r.render("overview"))   # (480, 640, 3) uint8
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from rehablfd.errors import ParameterError
from rehablfd.sim.mjcf import OffscreenRenderer
from rehablfd.sim.world import SimWorld

CAMERAS: tuple[str, ...] = ("overview", "side")


class SceneRenderer(OffscreenRenderer):
    """Renders ``world`` from its named cameras; a context manager that frees the GL context."""

    def __init__(self, world: SimWorld, width: int = 640, height: int = 480) -> None:
        if not (16 <= width <= 4096 and 16 <= height <= 4096):
            raise ParameterError(
                f"SceneRenderer: width/height must be 16..4096 pixels, got {width}x{height}"
            )
        super().__init__(world.model, width, height)
        self.world = world

    def render(self, camera: str = "overview") -> NDArray[np.uint8]:
        """One RGB frame (height, width, 3) of the current state from a named camera."""
        if camera not in CAMERAS:
            raise ParameterError(
                f"SceneRenderer.render: unknown camera {camera!r}, expected one of {CAMERAS}"
            )
        return self.rgb(self.world.data, camera)
