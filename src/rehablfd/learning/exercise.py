"""The exercise file: an open, versioned JSON document holding a learned exercise.

Example (weights shortened)::

    {
      "format": "rehab-lfd/exercise",
      "version": 1,
      "name": "elbow flexion",
      "source": "demos/elbow.csv",
      "frame": "body",
      "demonstrator_limb_length_m": 0.61,
      "duration_s": 6.0,
      "dmp": {
        "n_basis": 50, "alpha_z": 25.0, "beta_z": 6.25, "alpha_s": 4.605, "basis_overlap": 0.8,
        "regularisation": 1e-06, "tau_s": 6.0, "n_demo_samples": 1000,
        "normalisation": "positions in units of demonstrator_limb_length_m",
        "start_position": [0.0, 0.07, -0.93], "goal_position": [0.0, 0.07, -0.93],
        "start_quaternion_wxyz": [...], "goal_quaternion_wxyz": [...],
        "start_velocity": [0.0, 0.0, 0.0], "start_angular_velocity": [0.0, 0.0, 0.0],
        "weights_position": [[...], ...], "weights_orientation": [[...], ...],
        "basis_centers": [...], "basis_widths": [...]
      },
      "force_model": null
    }

``basis_centers`` / ``basis_widths`` are written for readers in other languages; on loading they
are recomputed from the gains and must agree. A file of another format or version, a missing or
malformed field, a value the DMP rejects, or numbers and a rolled-out path no demonstration gives
(:func:`rehablfd.learning.plausibility.check_dmp`: a weight of 1e12, a path that leaves the
workspace, moves too fast or not at all) raise :class:`~rehablfd.errors.InputFileError` naming the
file and the field.

A force model may be stored inside the exercise (``force_model``) or beside it in its own file
(``"format": "rehab-lfd/force-model"``).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from rehablfd import __version__
from rehablfd.errors import InputFileError, ParameterError
from rehablfd.files import read_versioned_json
from rehablfd.learning import dmp_core
from rehablfd.learning.dmp import CartesianDMP, DmpParams
from rehablfd.learning.force_model import ForceModel
from rehablfd.learning.plausibility import check_dmp
from rehablfd.patient_id import check_patient_id

EXERCISE_FORMAT = "rehab-lfd/exercise"
FORCE_MODEL_FORMAT = "rehab-lfd/force-model"
VERSION = 1
_BASIS_RTOL = 1e-9


@dataclass(frozen=True, eq=False)  # holds arrays: identity equality
class Exercise:
    """A learned exercise: the DMP and what it was learned from.

    Parameters
    ----------
    name : human-readable name.
    dmp : the learned DMP (it holds the demonstrator's limb length and the duration).
    source : the recording or CSV the demonstration came from ("" if unknown).
    force_model : an optional force model learned for a patient.
    """

    name: str
    dmp: CartesianDMP
    source: str = ""
    force_model: ForceModel | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name.strip():
            raise ParameterError(f"exercise name: expected a non-empty string, got {self.name!r}")
        if not isinstance(self.dmp, CartesianDMP):
            raise ParameterError(
                f"exercise dmp: expected a CartesianDMP, got {type(self.dmp).__name__}"
            )
        if not isinstance(self.source, str):
            raise ParameterError(
                f"exercise source: expected a string, got {type(self.source).__name__}"
            )
        if self.force_model is not None and not isinstance(self.force_model, ForceModel):
            raise ParameterError("exercise force_model: expected a ForceModel or None")

    @property
    def demonstrator_limb_length(self) -> float:
        """``L_demo`` [m]."""
        return self.dmp.limb_length

    @property
    def duration(self) -> float:
        """The demonstration's duration τ [s]."""
        return self.dmp.tau


# ---------------------------------------------------------------------- writing
def _dmp_to_dict(dmp: CartesianDMP) -> dict[str, Any]:
    p = dmp.params
    centers, widths = dmp_core.basis(p.n_basis, p.alpha_s, p.basis_overlap)
    return {
        "n_basis": p.n_basis,
        "alpha_z": p.alpha_z,
        "beta_z": p.beta_z,
        "alpha_s": p.alpha_s,
        "basis_overlap": p.basis_overlap,
        "regularisation": p.regularisation,
        "tau_s": dmp.tau,
        "n_demo_samples": dmp.n_demo_samples,
        "normalisation": "positions in units of demonstrator_limb_length_m",
        "start_position": dmp.start_position.tolist(),
        "goal_position": dmp.goal_position.tolist(),
        "start_quaternion_wxyz": dmp.start_quaternion.tolist(),
        "goal_quaternion_wxyz": dmp.goal_quaternion.tolist(),
        "start_velocity": dmp.start_velocity.tolist(),
        "start_angular_velocity": dmp.start_angular_velocity.tolist(),
        "weights_position": dmp.weights_position.tolist(),
        "weights_orientation": dmp.weights_orientation.tolist(),
        "basis_centers": centers.tolist(),
        "basis_widths": widths.tolist(),
    }


def exercise_to_dict(ex: Exercise) -> dict[str, Any]:
    """The JSON document of an exercise (module docstring)."""
    if not isinstance(ex, Exercise):
        raise ParameterError(f"save_exercise: expected an Exercise, got {type(ex).__name__}")
    return {
        "format": EXERCISE_FORMAT,
        "version": VERSION,
        "written_by": f"rehab-lfd {__version__}",
        "name": ex.name,
        "source": ex.source,
        "frame": "body",
        "demonstrator_limb_length_m": ex.demonstrator_limb_length,
        "duration_s": ex.duration,
        "dmp": _dmp_to_dict(ex.dmp),
        "force_model": None if ex.force_model is None else ex.force_model.to_dict(),
    }


def _write_json(path: str | Path, doc: dict[str, Any]) -> None:
    path = Path(path)
    try:
        path.write_text(json.dumps(doc, indent=1, allow_nan=False) + "\n", encoding="utf-8")
    except OSError as exc:
        raise InputFileError(f"{path}: cannot write ({exc.strerror})") from exc


def save_exercise(path: str | Path, ex: Exercise) -> None:
    """Write ``ex`` as an exercise JSON file."""
    _write_json(path, exercise_to_dict(ex))


def save_force_model(path: str | Path, model: ForceModel) -> None:
    """Write a force model as its own JSON file (``"format": "rehab-lfd/force-model"``)."""
    if not isinstance(model, ForceModel):
        raise ParameterError(f"save_force_model: expected a ForceModel, got {type(model).__name__}")
    _write_json(path, {"format": FORCE_MODEL_FORMAT, "version": VERSION, "model": model.to_dict()})


# ---------------------------------------------------------------------- reading
def _field(doc: dict[str, Any], key: str, where: str, kinds: type | tuple[type, ...]) -> Any:
    if key not in doc:
        raise ParameterError(f"field '{where}{key}': missing")
    value = doc[key]
    if isinstance(value, bool) and bool not in (kinds if isinstance(kinds, tuple) else (kinds,)):
        raise ParameterError(f"field '{where}{key}': expected a number, got {value!r}")
    if not isinstance(value, kinds):
        raise ParameterError(f"field '{where}{key}': unexpected type {type(value).__name__}")
    if isinstance(value, float) and not math.isfinite(value):
        raise ParameterError(f"field '{where}{key}': not finite")
    return value


def _dmp_from_dict(d: Any, limb_length: float) -> CartesianDMP:
    if not isinstance(d, dict):
        raise ParameterError("field 'dmp': expected an object")
    num = (int, float)
    params = DmpParams(
        n_basis=_field(d, "n_basis", "dmp.", int),
        alpha_z=_field(d, "alpha_z", "dmp.", num),
        beta_z=_field(d, "beta_z", "dmp.", num),
        alpha_s=_field(d, "alpha_s", "dmp.", num),
        basis_overlap=_field(d, "basis_overlap", "dmp.", num),
        regularisation=_field(d, "regularisation", "dmp.", num),
    )
    arrays = {}
    for key in (
        "start_position",
        "goal_position",
        "start_quaternion_wxyz",
        "goal_quaternion_wxyz",
        "start_velocity",
        "start_angular_velocity",
        "weights_position",
        "weights_orientation",
        "basis_centers",
        "basis_widths",
    ):
        try:
            arrays[key] = np.array(_field(d, key, "dmp.", list), dtype=float)
        except (TypeError, ValueError):
            raise ParameterError(f"field 'dmp.{key}': not an array of numbers") from None
    centers, widths = dmp_core.basis(params.n_basis, params.alpha_s, params.basis_overlap)
    for key, ref in (("basis_centers", centers), ("basis_widths", widths)):
        if arrays[key].shape != ref.shape or not np.allclose(
            arrays[key], ref, rtol=_BASIS_RTOL, atol=0
        ):
            raise ParameterError(
                f"field 'dmp.{key}': does not match the basis of n_basis/alpha_s/basis_overlap"
            )
    dmp = CartesianDMP(
        params,
        _field(d, "tau_s", "dmp.", num),
        arrays["weights_position"],
        arrays["weights_orientation"],
        arrays["start_position"],
        arrays["goal_position"],
        arrays["start_quaternion_wxyz"],
        arrays["goal_quaternion_wxyz"],
        limb_length,
        _field(d, "n_demo_samples", "dmp.", int),
        arrays["start_velocity"],
        arrays["start_angular_velocity"],
    )
    check_dmp(dmp)
    return dmp


def exercise_from_dict(doc: dict[str, Any]) -> Exercise:
    """Inverse of :func:`exercise_to_dict` (format and version already checked)."""
    num = (int, float)
    limb = _field(doc, "demonstrator_limb_length_m", "", num)
    dmp = _dmp_from_dict(doc.get("dmp"), limb)
    duration = _field(doc, "duration_s", "", num)
    if abs(duration - dmp.tau) > 1e-9 * max(1.0, dmp.tau):
        raise ParameterError(f"field 'duration_s': {duration} disagrees with dmp.tau_s {dmp.tau}")
    if doc.get("frame", "body") != "body":
        raise ParameterError(f"field 'frame': expected 'body', got {doc.get('frame')!r}")
    fm = doc.get("force_model")
    model = None
    if fm is not None:
        try:
            model = ForceModel.from_dict(fm)
        except ParameterError as exc:
            raise ParameterError(f"field 'force_model': {exc}") from None
    return Exercise(_field(doc, "name", "", str), dmp, _field(doc, "source", "", str), model)


def load_exercise(path: str | Path) -> Exercise:
    """Read an exercise JSON file.

    Raises
    ------
    InputFileError
        Missing or unreadable file, invalid JSON, another format or version, a missing or
        malformed field (named in the message).
    """
    doc = read_versioned_json(path, EXERCISE_FORMAT, VERSION, "exercise")
    try:
        return exercise_from_dict(doc)
    except ParameterError as exc:
        raise InputFileError(f"{path}: {exc}") from None


def load_force_model(path: str | Path) -> ForceModel:
    """Read a force-model JSON file written by :func:`save_force_model`."""
    doc = read_versioned_json(path, FORCE_MODEL_FORMAT, VERSION, "force model")
    try:
        return ForceModel.from_dict(doc.get("model"))  # type: ignore[arg-type]
    except ParameterError as exc:
        raise InputFileError(f"{path}: field 'model': {exc}") from None


def load_calibration(path: str | Path, patient_id: str | None, exercise_sha256: str) -> ForceModel:
    """Read a force model and check it was made for this exercise file (and this patient).

    The one check of a calibration file for ``rehab run`` (a patient: ``patient_id``) and
    ``rehab simulate --calibration`` (the simulated patient: ``None``, the file's patient is not
    checked). Either way the file must name the exercise file it was calibrated on
    (``exercise_sha256``, the SHA-256 of its bytes): a corridor of another exercise is another
    force profile over the phase, on which the session reverses again and again and times out
    (docs/learning.md, "What an exercise must be").

    Raises
    ------
    InputFileError
        Unreadable; no ``exercise_sha256`` (or, with a patient, no ``patient_id``); another
        patient's or another exercise's; a malformed model.
    """
    if patient_id is not None:
        check_patient_id(patient_id)
    doc = read_versioned_json(path, FORCE_MODEL_FORMAT, VERSION, "calibration")
    owner, made_for = doc.get("patient_id"), doc.get("exercise_sha256")
    if patient_id is not None and (owner is None or made_for is None):
        raise InputFileError(
            f"calibration {path}: does not say which patient and exercise it was made for (fields "
            "'patient_id', 'exercise_sha256'): calibrate this patient on this exercise first"
        )
    if made_for is None:
        raise InputFileError(
            f"calibration {path}: does not say which exercise it was made for (field 'exercise_sha256'): "
            "calibrate on this exercise first (rehab calibrate EXERCISE --out MODEL.json)"
        )
    if patient_id is not None and owner != patient_id:
        raise InputFileError(f"calibration {path}: made for patient {owner!r}, not {patient_id!r}")
    if made_for != exercise_sha256:
        raise InputFileError(
            f"calibration {path}: made for another exercise file (sha-256 {str(made_for)[:12]}..., "
            f"this one {exercise_sha256[:12]}...): calibrate {'this patient ' if patient_id else ''}"
            "on this exercise first"
        )
    try:
        return ForceModel.from_dict(doc.get("model"))  # type: ignore[arg-type]
    except ParameterError as exc:
        raise InputFileError(f"calibration {path}: field 'model': {exc}") from None


def save_calibration(
    path: str | Path, model: ForceModel, patient_id: str | None, exercise_sha256: str
) -> None:
    """Write a force model with the exercise file it was made for, and the patient (``None``: the
    simulated patient; ``rehab run`` refuses such a file)."""
    if not isinstance(model, ForceModel):
        raise ParameterError(f"save_calibration: expected a ForceModel, got {type(model).__name__}")
    doc: dict[str, Any] = {
        "format": FORCE_MODEL_FORMAT,
        "version": VERSION,
        "model": model.to_dict(),
        "exercise_sha256": exercise_sha256,
    }
    if patient_id is not None:
        doc["patient_id"] = check_patient_id(patient_id)
    _write_json(path, doc)
