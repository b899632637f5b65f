"""reconstruct gives, from the stored observations of a rendered clip, the arrays it gave before
it was split into its stages (tests/perception/data/reconstruct_golden.npz, made by
scripts/make_reconstruct_golden.py with the code before the split)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from rehablfd.perception.frames_io import Intrinsics
from rehablfd.perception.observe import Observations
from rehablfd.perception.reconstruct import Reconstruction, ReconstructParams, reconstruct

GOLDEN = Path(__file__).parent / "data" / "reconstruct_golden.npz"
#: the same inputs through the same arithmetic: equal up to a different BLAS's summation order
POS_ATOL_M = 1e-9
UNIT_ATOL = 1e-9  # rotations, quaternions [-]
ANGLE_ATOL_DEG = 1e-6
#: the configurations stored by the script (scripts/make_reconstruct_golden.py, CONFIGS)
CONFIGS: dict[str, dict[str, object]] = {
    "default": {},
    "trunk": {"shoulder": "trunk"},
    "per_frame": {"body_frame": "per-frame", "trunk_yaw": "keypoints"},
}


@pytest.fixture(scope="module")
def golden() -> dict[str, np.ndarray]:
    with np.load(GOLDEN) as data:
        return {k: data[k] for k in data.files}


def _observations(g: dict[str, np.ndarray]) -> Observations:
    arrays = {
        name[len("obs/") :]: g[name] for name in g if name.startswith("obs/") and g[name].ndim > 0
    }
    intr = Intrinsics(
        **{k: g[f"obs/intrinsics/{k}"].item() for k in ("width", "height", "fx", "fy", "cx", "cy")}
    )
    return Observations(
        fps=float(g["obs/fps"]),
        intrinsics=intr,
        backend=str(g["obs/backend"]),
        stage_ms={},
        **arrays,
    )


def _check(rec: Reconstruction, g: dict[str, np.ndarray], name: str) -> None:
    np.testing.assert_array_equal(rec.kept, g[f"{name}/kept"])
    np.testing.assert_array_equal(rec.bridged, g[f"{name}/bridged"])
    np.testing.assert_allclose(rec.times, g[f"{name}/times"], rtol=0, atol=1e-12)
    for field in ("points_camera", "origin_camera", "wrist_position_body"):
        np.testing.assert_allclose(
            getattr(rec, field), g[f"{name}/{field}"], rtol=0, atol=POS_ATOL_M, err_msg=field
        )
    for field in ("R_camera_body", "wrist_quat_body"):
        np.testing.assert_allclose(
            getattr(rec, field), g[f"{name}/{field}"], rtol=0, atol=UNIT_ATOL, err_msg=field
        )
    stored_angles = {k.split("/")[-1] for k in g if k.startswith(f"{name}/angles_deg/")}
    assert set(rec.angles_deg) == stored_angles
    for angle, series in rec.angles_deg.items():
        np.testing.assert_allclose(
            series, g[f"{name}/angles_deg/{angle}"], rtol=0, atol=ANGLE_ATOL_DEG, err_msg=angle
        )
        assert rec.rom_deg[angle] == pytest.approx(
            float(g[f"{name}/rom_deg/{angle}"]), abs=ANGLE_ATOL_DEG, nan_ok=True
        )
    assert rec.upper_arm_m == pytest.approx(float(g[f"{name}/upper_arm_m"]), abs=POS_ATOL_M)
    assert rec.forearm_m == pytest.approx(float(g[f"{name}/forearm_m"]), abs=POS_ATOL_M)
    assert rec.valid_frames == int(g[f"{name}/valid_frames"])
    assert rec.notes == tuple(n for n in g[f"{name}/notes"].tolist() if n)


@pytest.mark.parametrize("name", list(CONFIGS))
def test_reconstruct_gives_the_stored_arrays(golden: dict[str, np.ndarray], name: str) -> None:
    obs = _observations(golden)
    rec = reconstruct(obs, ReconstructParams(arm=str(golden["obs/arm"]), **CONFIGS[name]))  # type: ignore[arg-type]
    _check(rec, golden, name)


def test_reconstruct_does_not_change_its_input(golden: dict[str, np.ndarray]) -> None:
    obs = _observations(golden)
    before = obs.points_camera.copy()
    reconstruct(obs, ReconstructParams(arm=str(golden["obs/arm"])))
    np.testing.assert_array_equal(obs.points_camera, before)
