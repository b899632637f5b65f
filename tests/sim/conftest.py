"""One world per test module (building one takes ~20 ms without meshes); each test resets it."""

from __future__ import annotations

import pytest

from rehablfd.sim.scene import SimConfig
from rehablfd.sim.world import SimWorld


@pytest.fixture(scope="module")
def world() -> SimWorld:
    return SimWorld(config=SimConfig(visual_meshes=False))
