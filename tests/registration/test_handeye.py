"""Hand-eye calibration recovers the simulated mount; the file is checked on load."""

from __future__ import annotations

import json

import numpy as np
import pytest

from rehablfd.errors import InputFileError, ParameterError
from rehablfd.geometry import frames
from rehablfd.registration.handeye import calibrate_hand_eye, load_hand_eye, save_hand_eye
from rehablfd.sim.cameras.wrist.calibration import (
    SIM_INTRINSICS,
    SIM_T_FLANGE_WRIST_CAM,
    simulate_calibration_views,
)

#: recovered mount vs the true one, with 0.2 px corner noise and 12 poses
MOUNT_POS_ATOL_M = 0.003
MOUNT_ROT_ATOL_DEG = 0.5
#: exact data (no pixel noise)
EXACT_POS_ATOL_M = 1e-4
EXACT_ROT_ATOL_DEG = 0.01

T_BASE_BOARD = frames.transform(np.eye(3), np.array([0.5, 0.2, 0.0]))


def _errors(X: np.ndarray) -> tuple[float, float]:
    e = frames.invert(SIM_T_FLANGE_WRIST_CAM) @ X
    ang = np.degrees(np.arccos(np.clip((np.trace(e[:3, :3]) - 1) / 2, -1, 1)))
    return float(np.linalg.norm(e[:3, 3])), float(ang)


@pytest.mark.parametrize("method", ["park", "tsai", "daniilidis"])
@pytest.mark.parametrize("seed", [0, 1])
def test_recovers_the_simulated_mount(method: str, seed: int) -> None:
    v = simulate_calibration_views(T_BASE_BOARD, seed=seed)
    he = calibrate_hand_eye(v.T_base_flanges, v.T_cam_boards, SIM_INTRINSICS, method)
    dp, dr = _errors(he.T_flange_wrist_cam)
    assert dp < MOUNT_POS_ATOL_M and dr < MOUNT_ROT_ATOL_DEG, (dp, dr)
    assert he.residual_translation_m < 0.003 and he.residual_rotation_deg < 0.5


def test_exact_data_gives_the_exact_mount() -> None:
    v = simulate_calibration_views(T_BASE_BOARD, noise_px=0.0, seed=3)
    he = calibrate_hand_eye(v.T_base_flanges, v.T_cam_boards, SIM_INTRINSICS)
    dp, dr = _errors(he.T_flange_wrist_cam)
    assert dp < EXACT_POS_ATOL_M and dr < EXACT_ROT_ATOL_DEG


def test_too_few_poses_and_mismatched_lists_are_refused() -> None:
    v = simulate_calibration_views(T_BASE_BOARD, n_poses=6)
    with pytest.raises(ParameterError, match="at least 5 poses"):
        calibrate_hand_eye(v.T_base_flanges[:4], v.T_cam_boards[:4], SIM_INTRINSICS)
    with pytest.raises(ParameterError, match="6 robot poses but 5"):
        calibrate_hand_eye(v.T_base_flanges, v.T_cam_boards[:5], SIM_INTRINSICS)
    with pytest.raises(ParameterError, match="method"):
        calibrate_hand_eye(v.T_base_flanges, v.T_cam_boards, SIM_INTRINSICS, "magic")


def test_file_round_trip_and_checks(tmp_path) -> None:  # type: ignore[no-untyped-def]
    v = simulate_calibration_views(T_BASE_BOARD)
    he = calibrate_hand_eye(v.T_base_flanges, v.T_cam_boards, SIM_INTRINSICS)
    path = tmp_path / "hand_eye.json"
    save_hand_eye(path, he)
    back = load_hand_eye(path)
    np.testing.assert_allclose(back.T_flange_wrist_cam, he.T_flange_wrist_cam, atol=1e-12)
    assert back.intrinsics == SIM_INTRINSICS and back.n_poses == he.n_poses

    def broken(**changes: object) -> None:
        doc = json.loads(path.read_text()) | changes
        bad = tmp_path / "bad.json"
        bad.write_text(json.dumps(doc))
        load_hand_eye(bad)

    far = np.eye(4)
    far[:3, 3] = [0.0, 0.0, 0.5]
    with pytest.raises(InputFileError, match=r"0\.500 m from the flange"):
        broken(T_flange_wrist_cam=far.tolist())
    with pytest.raises(InputFileError, match="not a proper rotation"):
        broken(T_flange_wrist_cam=(2 * np.eye(4)).tolist())
    with pytest.raises(InputFileError, match="recalibrate"):
        broken(residual_translation_m=0.02)
    with pytest.raises(InputFileError, match="field 'format'"):
        broken(format="rehab-lfd/registration")
    doc = json.loads(path.read_text())
    del doc["intrinsics"]
    (tmp_path / "bad.json").write_text(json.dumps(doc))
    with pytest.raises(InputFileError, match="missing field 'intrinsics'"):
        load_hand_eye(tmp_path / "bad.json")


#: rendered board views (MuJoCo texture, 640x480, ChArUco corners): the whole chain
RENDERED_POS_ATOL_M = 0.004
RENDERED_ROT_ATOL_DEG = 0.5


@pytest.mark.slow
def test_recovers_the_mount_from_rendered_board_views() -> None:
    from rehablfd.registration.charuco import BoardSpec, board_pose
    from rehablfd.sim.cameras.wrist.scene import BoardInScene, SceneContent, WristCameraRenderer

    spec = BoardSpec()
    t_world_board = frames.transform(np.eye(3), np.array([0.5, 0.2, 0.0]))
    # the synthetic generator's poses, whose cameras look at the board's centre (board frame at its
    # corner there; here the textured box is centred on that point)
    centre = frames.transform(
        np.eye(3), [spec.squares_x * spec.square_m / 2, spec.squares_y * spec.square_m / 2, 0]
    )
    v = simulate_calibration_views(t_world_board, n_poses=10, noise_px=0.0, seed=5)
    content = SceneContent([], board=BoardInScene(spec, t_world_board @ centre))
    flanges, cams = [], []
    with WristCameraRenderer(content, SIM_INTRINSICS) as r:
        for f in v.T_base_flanges:
            frame = r.render(f @ SIM_T_FLANGE_WRIST_CAM)
            cams.append(board_pose(frame.color, spec, SIM_INTRINSICS))
            flanges.append(f)
    he = calibrate_hand_eye(flanges, cams, SIM_INTRINSICS)
    dp, dr = _errors(he.T_flange_wrist_cam)
    print(
        f"rendered hand-eye: {dp * 1e3:.2f} mm, {dr:.3f} deg; residual {he.residual_translation_m * 1e3:.2f} mm"
    )
    assert dp < RENDERED_POS_ATOL_M and dr < RENDERED_ROT_ATOL_DEG
