"""Shared fixtures: synthetic demonstrations and the DMPs learned from them (module-scoped, the
fits and rollouts take ~0.1 s each on the shared CI machine)."""

from __future__ import annotations

import pytest

from rehablfd.learning import synthetic
from rehablfd.learning.dmp import CartesianDMP
from rehablfd.learning.reference import ReferencePath
from rehablfd.learning.trajectory import Trajectory

DEMO_LIMB_LENGTH_M = 0.61  # the paper's demonstrator
PATIENT_LIMB_LENGTHS_M = (0.50, 0.53, 0.55, 0.61)  # the paper's four subjects (Table II)


@pytest.fixture(scope="session")
def demo() -> Trajectory:
    return synthetic.demonstration(
        "shoulder_rotation",
        n_samples=1000,
        duration=6.0,
        limb_length=DEMO_LIMB_LENGTH_M,
        range_deg=80.0,
    )


@pytest.fixture(scope="session")
def dmp(demo: Trajectory) -> CartesianDMP:
    return CartesianDMP.fit(demo, DEMO_LIMB_LENGTH_M)


@pytest.fixture(scope="session")
def path(dmp: CartesianDMP) -> ReferencePath:
    return dmp.reference_path(0.55)
