"""The files a session on a robot reads, loaded and cross-checked before anything is contacted:
the exercise, the calibration made for THIS patient on THIS exercise file, the registration.

Formats in docs/robot.md. Every problem is a one-line :class:`~rehablfd.errors.RehabError`.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from rehablfd.errors import InputFileError, ParameterError, RehabError
from rehablfd.files import file_sha256, read_versioned_json
from rehablfd.geometry import frames
from rehablfd.learning.exercise import VERSION, Exercise, load_calibration, load_exercise
from rehablfd.learning.force_model import ForceModel
from rehablfd.learning.plausibility import LIMB_LENGTH_RANGE_M
from rehablfd.patient_id import check_patient_id
from rehablfd.registration.result import Registration

REGISTRATION_FORMAT = "rehab-lfd/registration"


def load_registration(path: str | Path, patient_id: str) -> Registration:
    """Read a registration file made for ``patient_id`` (InputFileError otherwise)."""
    doc = read_versioned_json(path, REGISTRATION_FORMAT, VERSION, "registration")
    if doc.get("patient_id") != patient_id:
        raise InputFileError(
            f"registration {path}: made for patient {doc.get('patient_id')!r}, not {patient_id!r}"
        )
    try:
        T = frames.check_transform(np.asarray(doc.get("T_base_body"), dtype=float), "T_base_body")
    except (ParameterError, TypeError, ValueError) as exc:
        raise InputFileError(f"registration {path}: field 'T_base_body': {exc}") from None
    limb, arm = doc.get("limb_length_m"), doc.get("arm")
    if limb is not None and not (isinstance(limb, (int, float)) and 0.2 < float(limb) < 1.2):
        raise InputFileError(
            f"registration {path}: field 'limb_length_m': {limb!r} m is not a human arm"
        )
    if arm is not None and arm not in ("right", "left"):
        raise InputFileError(
            f"registration {path}: field 'arm': expected 'right' or 'left', got {arm!r}"
        )
    return Registration(patient_id, T, None if limb is None else float(limb), arm)


def save_registration(path: str | Path, reg: Registration) -> None:
    """Write a registration file (inverse of :func:`load_registration`)."""
    check_patient_id(reg.patient_id)
    doc = {
        "format": REGISTRATION_FORMAT,
        "version": VERSION,
        "patient_id": reg.patient_id,
        "T_base_body": np.asarray(reg.T_base_body, dtype=float).tolist(),
        "limb_length_m": reg.limb_length_m,
        "arm": reg.arm,
    }
    Path(path).write_text(json.dumps(doc, indent=2) + "\n", encoding="utf-8")


@dataclass(frozen=True, eq=False)
class RunFiles:
    """The files of a robot session, read and checked against each other."""

    exercise: Exercise
    exercise_sha256: str
    model: ForceModel
    registration: Registration | None


def load_run_files(
    exercise: Path,
    patient_id: str,
    calibration: Path | None,
    registration: Path | None,
    needs_registration: bool,
) -> RunFiles:
    """The exercise, its calibration for ``patient_id`` (required) and the registration
    (required when ``needs_registration``: the UR5e cannot place the exercise without it)."""
    ex = load_exercise(exercise)
    sha = file_sha256(exercise)
    if calibration is None:
        raise RehabError(
            f"no calibration for patient {patient_id!r}: a session needs the force model "
            "calibrated for this patient on this exercise (--calibration FILE)"
        )
    model = load_calibration(calibration, patient_id, sha)
    reg = None if registration is None else load_registration(registration, patient_id)
    if reg is None and needs_registration:
        raise RehabError(
            f"no registration for patient {patient_id!r}: the UR5e needs T_base_body "
            "(--registration FILE) to place the exercise"
        )
    return RunFiles(ex, sha, model, reg)


def limb_length_of(given: float | None, reg: Registration | None) -> float:
    """The patient's limb length [m]: ``given``, else the registration's; refused when neither
    says, or when it is not a human arm (:data:`LIMB_LENGTH_RANGE_M`)."""
    limb = given if given is not None else (reg.limb_length_m if reg else None)
    if limb is None:
        raise RehabError(
            "the patient's limb length is unknown: give --limb-length M or a registration with it"
        )
    lo, hi = LIMB_LENGTH_RANGE_M
    if not (math.isfinite(limb) and lo <= limb <= hi):
        raise ParameterError(
            f"limb length: {limb!r} m is not a human arm (expected {lo:g}..{hi:g} m)"
        )
    return float(limb)
