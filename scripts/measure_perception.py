"""Accuracy of the perception pipeline on rendered recordings with exact ground truth.

Reproduces the table "Measured on rendered recordings" of docs/perception.md: for each backend
and exercise, clips with the trunk turned -20°, 0° and +15° (640x480, 15 fps, 4 s, two
repetitions, seed 1, right arm), and per clip

* ``wrist_rms_cm``: RMS distance between the perceived and the true wrist path, body frame [cm];
* ``rom``, ``rom_gt``, ``rom_err``: range of motion of the exercise's main angle [deg];
* ``quat_err_mean_deg``: mean angle between the perceived and the true wrist orientation [deg];
* ``frame_err_deg``: angle between the perceived and the true body-frame orientation [deg];
* ``limb_m``: the perceived limb length L [m] (truth 0.55 m);

and per pair of yaws the RMS distance between the two body-frame paths after aligning their
first points [cm] (the issue's trunk-yaw invariance).

Backend ``oracle`` replaces the networks by the renderer's exact joint pixels with 1 px Gaussian
noise (tests/perception/pipeline_fixtures.py): it measures the geometry alone.

    MUJOCO_GL=egl .venv/bin/python scripts/measure_perception.py oracle mediapipe yolo \\
        --exercises elbow_flexion shoulder_rotation --yaws 0 --json out.jsonl

``--no-arm-fit`` switches off the limb-axis fit to the depth points (``ObserveParams(arm_fit=None)``,
:mod:`rehablfd.perception.arm_fit`): the pipeline before it, for the before/after comparison.
``--trunk-yaw keypoints`` gives the body frame's yaw from the shoulders' depths (the default before
the chest's plane); ``--shoulder trunk`` and ``--knuckle-wrist`` measure the two opt-ins (``PerceptionConfig.shoulder``,
``wrist_from_hand``); ``--limb-length 0.61 --seed 2`` renders the second set of clips of
docs/perception.md (a 0.61 m therapist). ``--depth-noise none`` renders the clips with perfect depth
(``DepthNoise.none()``: 1 mm quantisation only) and ``--pixel-noise 0`` gives the oracle exact
pixels: together they measure the pipeline's own floor, what a single view leaves when neither the
sensor nor the detector errs (docs/perception.md, "What limits the accuracy").

``--body human --phenotypes male_177 female_164 male_192_heavy`` renders the clips with the anny
body (sim/bodies/human.py) of each named phenotype, the camera at the phenotype's
distance of :data:`HUMAN_DISTANCE_M`; any library exercise can then be named, its main angle
the library's. Those rows add ``wrist_rms_aligned_cm`` (after the rigid alignment, Kabsch, of
the perceived onto the true path) and ``rom_gt_surface`` (the main angle's ROM from anny's COCO
surface keypoints instead of the joint centres, where the angle needs only shoulder, elbow and
wrist).

Clips are rendered once into ``--clips`` (default /tmp/rehab_perception_clips) and reused; delete
the folder after changing the renderer.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

import numpy as np

os.environ.setdefault("MUJOCO_GL", "egl")
ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests" / "perception"))

EXERCISES = ("elbow_flexion", "shoulder_rotation", "shoulder_abduction")
#: the exercise's main angle (the one it moves)
MAIN_ANGLE = {e: e for e in EXERCISES}
CLIP = {"width": 640, "height": 480, "fps": 15.0, "duration_s": 4.0, "repetitions": 2, "seed": 1}
#: camera distance [m] of the human phenotypes' clips (1.5-3 m between them)
HUMAN_DISTANCE_M = {"male_177": 1.9, "female_164": 2.2, "male_192_heavy": 2.6, "female_152": 1.6}


def main_angle(exercise: str) -> str:
    from rehablfd.patients import library

    return MAIN_ANGLE.get(exercise, library.exercise(exercise).main_angle)


def aligned_rms_m(a: np.ndarray, b: np.ndarray) -> float:
    """RMS distance [m] between paths ``a`` and ``b`` (n, 3) after the rigid motion (Kabsch) that
    best takes ``a`` onto ``b``."""
    ca, cb = a - a.mean(axis=0), b - b.mean(axis=0)
    u, _, vt = np.linalg.svd(ca.T @ cb)
    d = np.sign(np.linalg.det(vt.T @ u.T))
    r = vt.T @ np.diag([1.0, 1.0, d]) @ u.T
    return float(np.sqrt(np.mean(np.sum((ca @ r.T - cb) ** 2, axis=1))))


def surface_rom_deg(gt, angle: str) -> float:  # type: ignore[no-untyped-def]
    """ROM [deg] of ``angle`` from the surface (COCO) shoulder, elbow and wrist of a human clip's
    ground truth, in the true body frame; NaN for an angle that needs the hand."""
    from rehablfd.geometry import frames

    surf = gt.extra.get("surface_keypoints_camera")
    if surf is None or angle not in ("elevation", "shoulder_abduction", "elbow_flexion"):
        return float("nan")
    t_bc = frames.invert(gt.T_camera_body)
    pts = {
        k: frames.apply(t_bc, np.array(surf[f"{gt.arm}_{k}"]))
        for k in ("shoulder", "elbow", "wrist")
    }
    s, e, w = pts["shoulder"], pts["elbow"], pts["wrist"]
    u = (e - s) / np.linalg.norm(e - s, axis=1, keepdims=True)
    f = (w - e) / np.linalg.norm(w - e, axis=1, keepdims=True)
    if angle == "elbow_flexion":
        a = np.degrees(np.arccos(np.clip(np.sum(u * f, axis=1), -1, 1)))
    elif angle == "elevation":
        a = np.degrees(np.arccos(np.clip(-u[:, 2], -1, 1)))
    else:  # shoulder_abduction, ground_truth.py's definition
        lat = 1.0 if gt.arm == "right" else -1.0
        a = np.degrees(np.arctan2(lat * u[:, 0], -u[:, 2]))
    return float(np.nanmax(a) - np.nanmin(a))


def clip(
    root: Path,
    exercise: str,
    yaw: float,
    limb_length: float = 0.55,
    seed: int = 1,
    depth_noise: str = "d435",
    phenotype: str | None = None,
) -> Path:
    from rehablfd.sim.bodies.human import parse_phenotype
    from rehablfd.sim.cameras.depth_noise import DepthNoise
    from rehablfd.sim.cameras.recording import render_demonstration
    from rehablfd.sim.cameras.scene import CameraConfig

    tag = "" if (limb_length, seed) == (0.55, 1) else f"_L{limb_length:g}_s{seed}"
    tag += "" if depth_noise == "d435" else f"_{depth_noise}"
    human = {}
    if phenotype is not None:
        tag += f"_human_{phenotype}"
        human = {
            "body": "human",
            "phenotype": parse_phenotype(phenotype),
            "camera": CameraConfig(
                distance_m=HUMAN_DISTANCE_M.get(phenotype, 1.8),
                width=CLIP["width"],
                height=CLIP["height"],
            ),
        }
    p = root / f"{exercise}_{int(yaw)}{tag}"
    if not (p / "meta.json").exists():
        noise = DepthNoise() if depth_noise == "d435" else DepthNoise.none()
        render_demonstration(
            exercise,
            p,
            trunk_yaw_deg=yaw,
            limb_length=limb_length,
            noise=noise,
            **{**CLIP, "seed": seed},
            **human,
        )
    return p


def run(
    backend: str,
    path: Path,
    arm_fit: bool = True,
    shoulder: str = "keypoint",  # type: ignore[no-untyped-def]
    knuckle_wrist: bool = False,
    pixel_noise: float = 1.0,
    trunk_yaw: str = "chest",
):
    """(PerceptionResult, GroundTruth) of one clip with the pipeline's defaults (``arm_fit``
    False: without the limb-axis fit; ``shoulder`` / ``knuckle_wrist``: the opt-ins;
    ``pixel_noise``: the oracle's pixel error [px])."""
    from dataclasses import replace

    from pipeline_fixtures import oracle_result

    from rehablfd.perception.observe import ObserveParams
    from rehablfd.perception.pipeline import PerceptionConfig, perceive
    from rehablfd.sim.cameras.recording import load_ground_truth

    off = {} if arm_fit else {"arm_fit": None}
    opt = {"shoulder": shoulder, "wrist_from_hand": knuckle_wrist, "trunk_yaw": trunk_yaw}
    if backend == "oracle":
        return oracle_result(path, pixel_noise, **opt, **off)
    gt = load_ground_truth(path)
    cfg = PerceptionConfig(
        arm=gt.arm, backend=backend, observe=replace(ObserveParams(), **off), **opt
    )
    return perceive(path, config=cfg), gt


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument(
        "backends",
        nargs="*",
        default=["oracle", "mediapipe", "yolo"],
        choices=["oracle", "mediapipe", "yolo"],
    )
    from rehablfd.sim.bodies.human import PHENOTYPES
    from rehablfd.sim.bodies.motions import EXERCISES as LIBRARY

    ap.add_argument("--exercises", nargs="+", default=list(EXERCISES), choices=LIBRARY)
    ap.add_argument(
        "--body",
        choices=("capsules", "human"),
        default="capsules",
        help="the rendered body: capsules (default) or the anny human mesh",
    )
    ap.add_argument(
        "--phenotypes",
        nargs="+",
        default=["male_177"],
        choices=tuple(PHENOTYPES),
        help="the human phenotypes (--body human)",
    )
    ap.add_argument(
        "--yaws", nargs="+", type=float, default=[-20.0, 0.0, 15.0], help="trunk yaws [deg]"
    )
    ap.add_argument(
        "--clips",
        type=Path,
        default=Path("/tmp/rehab_perception_clips"),
        help="clip folder (cache)",
    )
    ap.add_argument(
        "--json", type=Path, default=None, help="also append every row to this JSON-lines file"
    )
    ap.add_argument(
        "--no-arm-fit",
        action="store_true",
        help="without the limb-axis fit (the pipeline before it)",
    )
    ap.add_argument(
        "--shoulder",
        choices=("keypoint", "trunk"),
        default="keypoint",
        help="the body frame's origin",
    )
    ap.add_argument(
        "--knuckle-wrist", action="store_true", help="refine the wrist from the middle knuckle"
    )
    ap.add_argument(
        "--trunk-yaw",
        choices=("chest", "keypoints"),
        default="chest",
        help="the body frame's yaw: the chest's plane (default) or the shoulders' depths",
    )
    ap.add_argument(
        "--limb-length", type=float, default=0.55, help="the rendered therapist's limb length [m]"
    )
    ap.add_argument("--seed", type=int, default=1, help="the renders' seed")
    ap.add_argument(
        "--depth-noise",
        choices=("d435", "none"),
        default="d435",
        help="the renders' depth: D435-like noise and holes, or perfect (1 mm steps)",
    )
    ap.add_argument(
        "--pixel-noise",
        type=float,
        default=1.0,
        help="the oracle's Gaussian pixel error [px] (0: the exact pixels)",
    )
    args = ap.parse_args(argv)

    from pipeline_fixtures import wrist_rms_m

    from rehablfd.geometry import quaternion as quat

    args.clips.mkdir(parents=True, exist_ok=True)
    sink = args.json.open("a", encoding="utf-8") if args.json else None

    def emit(row: dict) -> None:  # type: ignore[type-arg]
        line = json.dumps(row)
        print(line, flush=True)
        if sink is not None:
            sink.write(line + "\n")
            sink.flush()

    phenos = args.phenotypes if args.body == "human" else [None]
    for be in args.backends:
        for ph in phenos:
            for ex in args.exercises:
                paths: dict[float, np.ndarray] = {}
                direct: dict[float, np.ndarray] = {}
                for yaw in args.yaws:
                    try:
                        res, gt = run(
                            be,
                            clip(
                                args.clips,
                                ex,
                                yaw,
                                args.limb_length,
                                args.seed,
                                args.depth_noise,
                                ph,
                            ),
                            not args.no_arm_fit,
                            args.shoulder,
                            args.knuckle_wrist,
                            args.pixel_noise,
                            args.trunk_yaw,
                        )
                    except Exception as exc:  # noqa: BLE001 - a failed clip is a row of the table
                        emit(
                            {
                                "backend": be,
                                "phenotype": ph,
                                "exercise": ex,
                                "yaw": yaw,
                                "error": str(exc),
                            }
                        )
                        continue
                    paths[yaw] = res.trajectory.positions - res.trajectory.positions[0]
                    direct[yaw] = res.trajectory.positions
                    idx = np.array([k.index for k in res.keypoints])
                    qerr = np.degrees(
                        quat.angle_between(res.trajectory.quaternions, gt.wrist_quat_body[idx])
                    )
                    a = main_angle(ex)
                    rom_gt = gt.range_of_motion_deg(a)
                    extra = {}
                    if ph is not None:
                        idx_ = np.array([k.index for k in res.keypoints])
                        extra = {
                            "phenotype": ph,
                            "main_angle": a,
                            "wrist_rms_aligned_cm": round(
                                100
                                * aligned_rms_m(
                                    res.trajectory.positions, gt.wrist_position_body[idx_]
                                ),
                                2,
                            ),
                            "rom_gt_surface": round(surface_rom_deg(gt, a), 1),
                        }
                    emit(
                        {
                            **extra,
                            "backend": be,
                            "arm_fit": not args.no_arm_fit,
                            "shoulder": args.shoulder,
                            "knuckle_wrist": args.knuckle_wrist,
                            "limb_length": args.limb_length,
                            "seed": args.seed,
                            "trunk_yaw": args.trunk_yaw,
                            "depth_noise": args.depth_noise,
                            "pixel_noise": args.pixel_noise if be == "oracle" else None,
                            "exercise": ex,
                            "yaw": yaw,
                            "wrist_rms_cm": round(100 * wrist_rms_m(res, gt), 2),
                            "rom": round(res.rom_deg[a], 1),
                            "rom_gt": round(rom_gt, 1),
                            "rom_err": round(res.rom_deg[a] - rom_gt, 1),
                            "quat_err_mean_deg": round(float(np.nanmean(qerr)), 1),
                            "frame_err_deg": round(
                                float(
                                    np.degrees(
                                        np.arccos(
                                            np.clip(
                                                (
                                                    np.trace(
                                                        res.R_camera_body[0].T
                                                        @ gt.T_camera_body[:3, :3]
                                                    )
                                                    - 1.0
                                                )
                                                / 2.0,
                                                -1.0,
                                                1.0,
                                            )
                                        )
                                    )
                                ),
                                2,
                            ),
                            "limb_m": round(res.limb_length_m, 3),
                            "fps": round(res.processing_fps, 1),
                        }
                    )
                yaws = list(args.yaws)
                for i in range(len(yaws)):
                    for j in range(i + 1, len(yaws)):
                        if yaws[i] not in paths or yaws[j] not in paths:
                            continue
                        a_, b_ = paths[yaws[i]], paths[yaws[j]]
                        n = min(len(a_), len(b_))
                        rms = float(np.sqrt(np.mean(np.sum((a_[:n] - b_[:n]) ** 2, axis=1))))
                        da, db = direct[yaws[i]], direct[yaws[j]]
                        m = min(len(da), len(db))
                        rms_direct = float(np.sqrt(np.mean(np.sum((da[:m] - db[:m]) ** 2, axis=1))))
                        emit(
                            {
                                "backend": be,
                                "phenotype": ph,
                                "arm_fit": not args.no_arm_fit,
                                "exercise": ex,
                                "yaw_pair": [yaws[i], yaws[j]],
                                "path_rms_cm": round(100 * rms, 2),
                                "path_rms_direct_cm": round(100 * rms_direct, 2),
                            }
                        )
    if sink is not None:
        sink.close()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
