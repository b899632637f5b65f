"""The functional joint centre on rendered human-body clips: the body frame's origin depends
less on the trunk's yaw than the shoulder keypoint's (issue 16; docs/perception.md, "A
functional joint centre").

Skipped only where ``torch`` or ``anny`` (extra ``rehab-lfd[human]``) or MuJoCo are missing;
REHAB_NO_SKIP=1 turns such a skip into a failure in CI.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("mujoco")
pytest.importorskip("torch", reason="the human body needs torch (pip install 'rehab-lfd[human]')")
pytest.importorskip("anny", reason="the human body needs anny (pip install 'rehab-lfd[human]')")

from pipeline_fixtures import oracle_observations

from rehablfd.perception.reconstruct import ReconstructParams, reconstruct

YAWS = (-20.0, 15.0)


def _render(root: Path, yaw: float) -> Path:
    from rehablfd.sim.bodies.human import parse_phenotype
    from rehablfd.sim.cameras.recording import render_demonstration
    from rehablfd.sim.cameras.scene import CameraConfig

    return render_demonstration(
        "shoulder_abduction",
        root / f"abd_{int(yaw)}",
        trunk_yaw_deg=yaw,
        duration_s=3.0,
        fps=10.0,
        width=640,
        height=480,
        seed=1,
        repetitions=1,
        body="human",
        phenotype=parse_phenotype("male_177"),
        camera=CameraConfig(distance_m=1.9, width=640, height=480),
    )


@pytest.fixture(scope="module")
def clips(tmp_path_factory):  # type: ignore[no-untyped-def]
    root = tmp_path_factory.mktemp("jc")
    return {yaw: oracle_observations(_render(root, yaw), 1.0) for yaw in YAWS}


def _origin_error_body(obs, gt, shoulder: str) -> np.ndarray:  # type: ignore[no-untyped-def]
    """The origin's mean error against the true GH joint centre, body axes (3,) [m]."""
    rec = reconstruct(obs, ReconstructParams(arm=gt.arm, shoulder=shoulder))
    d = rec.origin_camera - gt.shoulder_camera[rec.kept]
    return np.mean(np.einsum("nji,nj->ni", rec.R_camera_body, d), axis=0)


def test_the_functional_origin_moves_less_with_the_trunk_yaw(clips) -> None:  # type: ignore[no-untyped-def]
    """Shoulder abduction at trunk yaw -20 and +15 deg, exact pixels (+1 px), a human body 1.9 m
    away: the origin's forward (y) offset from the true joint centre differs between the two
    yaws by <= 0.6 cm with the functional centre (measured 0.38 cm; the keypoint 0.77 cm) and by
    less than with the keypoint; its error is <= 1.6 cm in both (measured 1.23 / 0.91 cm)."""
    key = {yaw: _origin_error_body(*clips[yaw], "keypoint") for yaw in YAWS}
    fun = {yaw: _origin_error_body(*clips[yaw], "functional") for yaw in YAWS}
    dy_key = abs(key[YAWS[0]][1] - key[YAWS[1]][1])
    dy_fun = abs(fun[YAWS[0]][1] - fun[YAWS[1]][1])
    assert dy_fun <= 0.006
    assert dy_fun < dy_key
    for yaw in YAWS:
        assert np.linalg.norm(fun[yaw]) <= 0.016, yaw


def test_demo_json_records_the_functional_origin(clips, tmp_path) -> None:  # type: ignore[no-untyped-def]
    """PerceptionConfig(shoulder='functional') is what DEMO.json records, with the fit's note."""
    import json

    from rehablfd.perception.pipeline import PerceptionConfig, result_from, write_outputs

    obs, gt = clips[YAWS[0]]
    res = result_from(obs, PerceptionConfig(arm=gt.arm, shoulder="functional"))
    write_outputs(res, tmp_path / "DEMO.csv")
    doc = json.loads((tmp_path / "DEMO.json").read_text(encoding="utf-8"))
    assert doc["shoulder"] == "functional"
    assert any(
        n.startswith("shoulder: functional joint centre (the elbow's sphere") for n in doc["notes"]
    )
