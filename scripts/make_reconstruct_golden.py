"""Write tests/perception/data/reconstruct_golden.npz: the observations of a rendered clip and
what :func:`rehablfd.perception.reconstruct.reconstruct` made of them.

The clip is the tests' small shoulder abduction (320x240, 10 fps, 2 s, seed 0, the default depth
noise), seen by the oracle detectors (the renderer's joint pixels + 1 px noise,
tests/perception/pipeline_fixtures.py); the outputs are those of three configurations
(:data:`CONFIGS`). tests/perception/test_reconstruct_golden.py checks that reconstruct still
gives them from the stored observations. Made with the code before reconstruct was split into
its stages (issue 18); rerun after a change that is meant to change reconstruct's figures, and
say why in the commit:

    MUJOCO_GL=egl PYTHONPATH=src .venv/bin/python scripts/make_reconstruct_golden.py
"""

from __future__ import annotations

import os
import sys
import tempfile
from dataclasses import asdict, fields, replace
from pathlib import Path

import numpy as np

os.environ.setdefault("MUJOCO_GL", "egl")
ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests" / "perception"))

OUT = ROOT / "tests" / "perception" / "data" / "reconstruct_golden.npz"
#: the ReconstructParams overrides of each stored result (besides arm)
CONFIGS: dict[str, dict[str, object]] = {
    "default": {},
    "trunk": {"shoulder": "trunk"},
    "per_frame": {"body_frame": "per-frame", "trunk_yaw": "keypoints"},
}
#: the Observations fields stored (all arrays; fps, backend and intrinsics apart)
OBS_ARRAYS = (
    "frame_indices",
    "timestamps",
    "uv",
    "confidence",
    "points_camera",
    "people",
    "no_depth",
    "depth_from_bone",
    "arm_points",
    "chest_points",
)


def main() -> None:
    from pipeline_fixtures import oracle_observations

    from rehablfd.perception.reconstruct import ReconstructParams, reconstruct
    from rehablfd.sim.cameras.recording import render_demonstration

    with tempfile.TemporaryDirectory() as tmp:
        clip = render_demonstration(
            "shoulder_abduction",
            Path(tmp) / "clip",
            width=320,
            height=240,
            fps=10.0,
            duration_s=2.0,
            repetitions=1,
            seed=0,
        )
        obs, gt = oracle_observations(clip)
    obs = replace(obs, stage_ms={})
    data: dict[str, np.ndarray] = {
        f"obs/{name}": np.asarray(getattr(obs, name)) for name in OBS_ARRAYS
    }
    data["obs/fps"] = np.asarray(obs.fps)
    data["obs/backend"] = np.asarray(obs.backend)
    data["obs/arm"] = np.asarray(gt.arm)
    for key, value in asdict(obs.intrinsics).items():
        data[f"obs/intrinsics/{key}"] = np.asarray(value)
    for name, overrides in CONFIGS.items():
        rec = reconstruct(obs, ReconstructParams(arm=gt.arm, **overrides))  # type: ignore[arg-type]
        for f in fields(rec):
            value = getattr(rec, f.name)
            if isinstance(value, dict):
                for key, v in value.items():
                    data[f"{name}/{f.name}/{key}"] = np.asarray(v)
            elif f.name == "notes":
                data[f"{name}/notes"] = np.asarray(list(value) or [""])
            else:
                data[f"{name}/{f.name}"] = np.asarray(value)
    OUT.parent.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(OUT, **data)
    print(f"{OUT}: {len(data)} arrays, {OUT.stat().st_size / 1024:.0f} KiB")


if __name__ == "__main__":
    main()
