"""The exercise file: round trip, and clear errors for unknown versions and edited files."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from rehablfd.errors import InputFileError, ParameterError
from rehablfd.learning.dmp import CartesianDMP
from rehablfd.learning.exercise import (
    Exercise,
    load_exercise,
    load_force_model,
    save_exercise,
    save_force_model,
)
from rehablfd.learning.force_model import ForceModel


@pytest.fixture(scope="module")
def force_model() -> ForceModel:
    rng = np.random.default_rng(0)
    s = rng.uniform(0.01, 1.0, 300)
    return ForceModel.from_samples(s, 8.0 + 3.0 * s + rng.normal(0, 0.4, 300), max_components=2)


@pytest.fixture
def saved(tmp_path: Path, dmp: CartesianDMP, force_model: ForceModel) -> Path:
    path = tmp_path / "ex.json"
    save_exercise(path, Exercise("shoulder rotation", dmp, "demo.csv", force_model))
    return path


def test_round_trip(saved: Path, dmp: CartesianDMP, force_model: ForceModel) -> None:
    ex = load_exercise(saved)
    assert ex.name == "shoulder rotation" and ex.source == "demo.csv"
    assert ex.demonstrator_limb_length == dmp.limb_length and ex.duration == dmp.tau
    assert ex.dmp.params == dmp.params
    np.testing.assert_array_equal(ex.dmp.weights_position, dmp.weights_position)
    np.testing.assert_array_equal(ex.dmp.weights_orientation, dmp.weights_orientation)
    assert ex.force_model is not None
    assert ex.force_model.corridor().limits(0.3) == force_model.corridor().limits(0.3)
    a, b = ex.dmp.rollout(0.5, dt=0.1), dmp.rollout(0.5, dt=0.1)
    np.testing.assert_array_equal(a.positions, b.positions)


def test_document_is_open_and_versioned(saved: Path) -> None:
    doc = json.loads(saved.read_text())
    assert doc["format"] == "rehab-lfd/exercise" and doc["version"] == 1
    assert doc["frame"] == "body"
    assert len(doc["dmp"]["basis_centers"]) == doc["dmp"]["n_basis"]


def _edit(path: Path, edit) -> Path:
    doc = json.loads(path.read_text())
    edit(doc)
    path.write_text(json.dumps(doc))
    return path


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (lambda d: d.update(version=2), "field 'version'.*version 2"),
        (lambda d: d.update(format="something-else"), "field 'format'"),
        (lambda d: d.pop("demonstrator_limb_length_m"), "demonstrator_limb_length_m"),
        (lambda d: d.update(demonstrator_limb_length_m=-1.0), "limb_length"),
        (lambda d: d["dmp"].pop("weights_position"), "dmp.weights_position"),
        (lambda d: d["dmp"]["weights_position"].pop(), "weights_position: expected shape"),
        (lambda d: d["dmp"].update(alpha_z="fast"), "dmp.alpha_z"),
        (lambda d: d["dmp"].update(n_basis=True), "dmp.n_basis"),
        (lambda d: d["dmp"]["start_quaternion_wxyz"].__setitem__(0, 5.0), "start_quaternion"),
        (lambda d: d["dmp"].update(alpha_s=3.0), "dmp.basis_centers"),
        (lambda d: d["dmp"].update(tau_s=0.0), "tau"),
        (lambda d: d.update(duration_s=1.0), "duration_s"),
        (lambda d: d.update(dmp=[1, 2]), "field 'dmp'"),
        (lambda d: d["force_model"].pop("means"), "force_model.*means"),
        (lambda d: d.update(name=""), "name"),
    ],
)
def test_edited_files_are_rejected_naming_the_field(saved: Path, edit, message: str) -> None:
    with pytest.raises(InputFileError, match=message):
        load_exercise(_edit(saved, edit))


def test_truncated_and_missing_files(saved: Path, tmp_path: Path) -> None:
    text = saved.read_text()
    saved.write_text(text[: len(text) // 2])
    with pytest.raises(InputFileError, match="not valid JSON"):
        load_exercise(saved)
    with pytest.raises(InputFileError, match="cannot read"):
        load_exercise(tmp_path / "missing.json")
    (tmp_path / "list.json").write_text("[1, 2]")
    with pytest.raises(InputFileError, match="format"):
        load_exercise(tmp_path / "list.json")


def test_force_model_file(tmp_path: Path, force_model: ForceModel) -> None:
    path = tmp_path / "force.json"
    save_force_model(path, force_model)
    again = load_force_model(path)
    np.testing.assert_array_equal(again.covariances, force_model.covariances)
    assert again.n_components == force_model.n_components
    with pytest.raises(InputFileError, match="format"):
        load_exercise(path)


def test_exercise_validation(dmp: CartesianDMP) -> None:
    with pytest.raises(ParameterError, match="dmp"):
        Exercise("x", "not a dmp")  # type: ignore[arg-type]
