"""Offscreen pictures of the simulated scene (figures, videos of a session).

Headless machines need an OpenGL backend: set ``MUJOCO_GL=egl`` (or ``osmesa``) before MuJoCo
is first imported. The model carries two fixed cameras, ``overview`` and ``side``.

Example::

    with SceneRenderer(world, width=640, height=480) as r:
        frames = []
        for _ in range(n):
            ...                                   # step the backend
            frames.append(r.render("overview"))   # (480, 640, 3) uint8
"""

from __future__ import annotations

from types import TracebackType
from typing import Self

import numpy as np
from numpy.typing import NDArray

from rehablfd.errors import MissingDependencyError, ParameterError
from rehablfd.sim._mujoco import mujoco
from rehablfd.sim.world import SimWorld

CAMERAS: tuple[str, ...] = ("overview", "side")


class SceneRenderer:
    """Renders ``world`` from its named cameras; a context manager that frees the GL context."""

    def __init__(self, world: SimWorld, width: int = 640, height: int = 480) -> None:
        if not (16 <= width <= 4096 and 16 <= height <= 4096):
            raise ParameterError(f"SceneRenderer: width/height must be 16..4096 pixels, got {width}x{height}")
        self.world = world
        try:
            self._renderer = mujoco.Renderer(world.model, height, width)
        except Exception as exc:
            raise MissingDependencyError(
                f"no OpenGL context for offscreen rendering ({exc}); set MUJOCO_GL=egl or osmesa"
            ) from exc

    def render(self, camera: str = "overview") -> NDArray[np.uint8]:
        """One RGB frame (height, width, 3) of the current state from a named camera."""
        if camera not in CAMERAS:
            raise ParameterError(f"SceneRenderer.render: unknown camera {camera!r}, expected one of {CAMERAS}")
        self._renderer.update_scene(self.world.data, camera=camera)
        return np.asarray(self._renderer.render(), dtype=np.uint8).copy()

    def close(self) -> None:
        self._renderer.close()

    def __enter__(self) -> Self:
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None) -> None:
        self.close()
