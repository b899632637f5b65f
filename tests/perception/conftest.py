"""Shared fixtures for the perception tests: small synthetic RGB-D recordings with exact ground truth.

All recordings are rendered once per test session (session-scoped) into a pytest temporary folder,
lazily: a test that does not ask for a fixture does not pay for it. Every recording is 320x240
(the D435 camera model scaled: fx = fy = 307.5 px), 10 fps, 2 s = 20 frames, one repetition,
seed 0, with the default D435-like depth noise; the ground truth is read with
``rehablfd.sim.cameras.recording.load_ground_truth(path)``.

| fixture | what |
|---|---|
| ``synthetic_recording(exercise="elbow_flexion", **kw)`` | factory: render (or reuse) a folder recording with any ``render_demonstration`` keywords; returns its path |
| ``elbow_folder`` | right elbow flexion-extension, ``rgbd-folder/1``, trunk yaw 0 |
| ``rotation_folder`` | right shoulder internal-external rotation (elbow at 90°) |
| ``abduction_folder`` | right shoulder abduction-adduction |
| ``elbow_yaw_minus20_folder`` / ``elbow_yaw_plus15_folder`` | elbow flexion with the trunk turned -20° / +15° |
| ``elbow_left_folder`` | left-arm elbow flexion |
| ``elbow_sway_folder`` | elbow flexion while the whole person sways 8 cm sideways (4 cm forward-back): same body-frame paths |
| ``two_people_folder`` / ``no_person_folder`` / ``occluded_arm_folder`` / ``no_arm_depth_folder`` | bad-input scenarios (elbow flexion) |
| ``elbow_db3`` | the elbow clip written as a RealSense ``.db3`` (ground truth in ``X.gt.json``) |
| ``real_person_photo`` | an RGB uint8 photo of a real person shipped by an installed package (scikit-image's ``astronaut``), or ``None`` |
| ``real_person_photos`` | all such photos by name (``astronaut``, ``cameraman``; Debian ``messi5`` if present), maybe empty |

Rendering needs MuJoCo (``MUJOCO_GL=egl``); fixtures skip the test when MuJoCo cannot render.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest

os.environ.setdefault("MUJOCO_GL", "egl")

SMALL = {"width": 320, "height": 240, "fps": 10.0, "duration_s": 2.0, "repetitions": 1, "seed": 0}


@pytest.fixture(scope="session")
def synthetic_recording(tmp_path_factory: pytest.TempPathFactory) -> Callable[..., Path]:
    """Factory ``make(exercise="elbow_flexion", fmt="folder", **render_kwargs) -> Path`` (cached)."""
    pytest.importorskip("mujoco")
    from rehablfd.errors import MissingDependencyError
    from rehablfd.sim.cameras.recording import render_demonstration

    root = tmp_path_factory.mktemp("synthetic")
    cache: dict[tuple[Any, ...], Path] = {}

    def make(exercise: str = "elbow_flexion", fmt: str = "folder", **kw: Any) -> Path:
        args = {**SMALL, **kw}
        key = (exercise, fmt, tuple(sorted(args.items())))
        if key not in cache:
            name = f"{exercise}_{len(cache):02d}" + (".db3" if fmt == "db3" else "")
            try:
                cache[key] = render_demonstration(exercise, root / name, fmt=fmt, **args)
            except MissingDependencyError as exc:
                pytest.skip(f"cannot render synthetic recordings here: {exc}")
        return cache[key]

    return make


@pytest.fixture(scope="session")
def elbow_folder(synthetic_recording: Callable[..., Path]) -> Path:
    return synthetic_recording("elbow_flexion")


@pytest.fixture(scope="session")
def rotation_folder(synthetic_recording: Callable[..., Path]) -> Path:
    return synthetic_recording("shoulder_rotation")


@pytest.fixture(scope="session")
def abduction_folder(synthetic_recording: Callable[..., Path]) -> Path:
    return synthetic_recording("shoulder_abduction")


@pytest.fixture(scope="session")
def elbow_yaw_minus20_folder(synthetic_recording: Callable[..., Path]) -> Path:
    return synthetic_recording("elbow_flexion", trunk_yaw_deg=-20.0)


@pytest.fixture(scope="session")
def elbow_yaw_plus15_folder(synthetic_recording: Callable[..., Path]) -> Path:
    return synthetic_recording("elbow_flexion", trunk_yaw_deg=15.0)


@pytest.fixture(scope="session")
def elbow_left_folder(synthetic_recording: Callable[..., Path]) -> Path:
    return synthetic_recording("elbow_flexion", arm="left")


@pytest.fixture(scope="session")
def elbow_sway_folder(synthetic_recording: Callable[..., Path]) -> Path:
    return synthetic_recording("elbow_flexion", sway_m=0.08)


@pytest.fixture(scope="session")
def two_people_folder(synthetic_recording: Callable[..., Path]) -> Path:
    return synthetic_recording("elbow_flexion", scenario="two_people")


@pytest.fixture(scope="session")
def no_person_folder(synthetic_recording: Callable[..., Path]) -> Path:
    return synthetic_recording("elbow_flexion", scenario="no_person")


@pytest.fixture(scope="session")
def occluded_arm_folder(synthetic_recording: Callable[..., Path]) -> Path:
    return synthetic_recording("elbow_flexion", scenario="occluded_arm")


@pytest.fixture(scope="session")
def no_arm_depth_folder(synthetic_recording: Callable[..., Path]) -> Path:
    return synthetic_recording("elbow_flexion", scenario="no_arm_depth")


@pytest.fixture(scope="session")
def elbow_db3(synthetic_recording: Callable[..., Path]) -> Path:
    pytest.importorskip("pyrealsense2")
    return synthetic_recording("elbow_flexion", fmt="db3")


def find_real_person_photos() -> dict[str, np.ndarray]:
    """Photos of real people (RGB uint8) that installed packages ship, by name; may be empty.

    scikit-image (``pip install scikit-image``) ships ``astronaut`` (Eileen Collins, NASA portrait,
    public domain; head, shoulders, elbows in view; MediaPipe pose finds her) and ``camera`` (the
    "cameraman", grayscale, a standing man with a tripod camera; MediaPipe pose finds him). Debian's
    ``opencv-doc`` samples (``messi5.jpg``) are used when present.
    """
    photos: dict[str, np.ndarray] = {}
    try:
        from skimage import data

        photos["astronaut"] = np.ascontiguousarray(data.astronaut()[:, :, :3].astype(np.uint8))
        gray = data.camera().astype(np.uint8)
        photos["cameraman"] = np.ascontiguousarray(np.repeat(gray[:, :, None], 3, axis=2))
    except Exception:  # noqa: BLE001, S110 - absent or broken package: no photo from it
        pass
    for candidate in (
        Path("/usr/share/opencv4/samples/data/messi5.jpg"),
        Path("/usr/share/doc/opencv-doc/examples/data/messi5.jpg"),
    ):
        if candidate.is_file():
            import cv2

            bgr = cv2.imread(str(candidate), cv2.IMREAD_COLOR)
            if bgr is not None:
                photos["messi5"] = np.ascontiguousarray(bgr[:, :, ::-1])
                break
    return photos


def find_real_person_photo() -> np.ndarray | None:
    """One RGB uint8 photo of a real person (the first of :func:`find_real_person_photos`) or None."""
    photos = find_real_person_photos()
    return next(iter(photos.values()), None)


@pytest.fixture(scope="session")
def real_person_photo() -> np.ndarray | None:
    """A real person photo (RGB uint8) or None when no package ships one; tests should skip on None."""
    return find_real_person_photo()


@pytest.fixture(scope="session")
def real_person_photos() -> dict[str, np.ndarray]:
    """All real-person photos found offline, by name (may be empty)."""
    return find_real_person_photos()
