"""What a registration gives ``rehab run``: where the patient sits in the robot's base frame."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]


@dataclass(frozen=True, eq=False)
class Registration:
    """Where the patient sits: ``T_base_body`` (4, 4), and optionally the limb length [m] and arm.

    Read and written by :mod:`rehablfd.session.files` (docs/robot.md has the file format).
    """

    patient_id: str
    T_base_body: Array
    limb_length_m: float | None = None
    arm: str | None = None
