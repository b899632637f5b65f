"""``rehab perceive RECORDING``: the therapist's RGB-D video -> body-frame wrist trajectory."""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

from rehablfd.cli import _args

HELP = (
    "Extract the demonstrated 6-DoF wrist trajectory (body frame) from an RGB-D recording: "
    "writes DEMO.csv (trajectory) and DEMO.json (limb lengths, keypoints, joint angles, ROM)."
)


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("recording", help="rgbd-folder/1 folder, RealSense .bag/.db3, or 'live'")
    p.add_argument(
        "--arm",
        choices=("right", "left"),
        default="right",
        help="the exercising arm (default right)",
    )
    p.add_argument(
        "--backend",
        choices=("mediapipe", "yolo"),
        default="mediapipe",
        help="body keypoints: mediapipe (default, offline) or yolo (YOLO11n-pose; scripts/setup_yolo.sh)",
    )
    p.add_argument(
        "--body-frame",
        choices=("first", "per-frame"),
        default="first",
        help="body-frame orientation from the first frame (default, the paper's) or every frame",
    )
    p.add_argument(
        "--out",
        type=_args.path,
        required=True,
        help="trajectory CSV to write; DEMO.json goes beside it",
    )
    p.add_argument(
        "--overlay", type=Path, help="also write the video with the detected skeleton drawn (MP4)"
    )
    _args.add_force_option(p)
    p.add_argument(
        "--no-hands", action="store_true", help="skip hand landmarks (no forearm rotation)"
    )
    p.add_argument(
        "--pose-rate",
        type=float,
        default=15.0,
        metavar="HZ",
        help="run the body model at about HZ at most (default 15: every 2nd frame of a 30 fps "
        "recording, every frame of a 15 fps one; the frames between are interpolated "
        "before the 3 Hz low-pass); 0 runs it on every frame",
    )
    p.add_argument(
        "--shoulder",
        choices=("keypoint", "trunk"),
        default="keypoint",
        help="the body frame's origin: the shoulder keypoint of every frame (default) or the "
        "shoulder fixed in the trunk (placed over the first 0.5 s at rest, carried by the "
        "other shoulder and the hips; a smaller ROM error on the renders, docs/perception.md)",
    )
    p.add_argument(
        "--trunk-yaw",
        choices=("chest", "keypoints"),
        default="chest",
        help="the body frame's turn about the trunk's axis: from the plane of the chest's depth "
        "pixels (default) or from the two shoulders' depths (the paper's keypoints alone); "
        "pitch and roll come from the keypoints either way (docs/perception.md)",
    )
    p.add_argument(
        "--knuckle-wrist",
        action="store_true",
        help="refine the wrist from the hand model's middle knuckle (experimental: more "
        "accurate on one set of renders, less on another; docs/perception.md)",
    )
    p.add_argument("--quiet", action="store_true", help="no progress bar")


class ProgressBar:
    """A one-line text progress bar on stderr (frames done / total, frames per second)."""

    def __init__(self, stream=None, width: int = 30) -> None:  # type: ignore[no-untyped-def]
        self.stream = stream if stream is not None else sys.stderr
        self.width, self.start, self._last, self._drawn = width, time.perf_counter(), 0.0, False

    def __call__(self, done: int, total: int | None) -> None:
        now = time.perf_counter()
        if now - self._last < 0.1 and done != total:
            return
        self._last = now
        self._drawn = True
        fps = done / max(now - self.start, 1e-9)
        if total:
            filled = int(self.width * done / total)
            bar = "#" * filled + "-" * (self.width - filled)
            self.stream.write(f"\rperceive [{bar}] {done}/{total} frames  {fps:5.1f} fps")
        else:
            self.stream.write(f"\rperceive {done} frames  {fps:5.1f} fps")
        self.stream.flush()

    def close(self) -> None:
        if self._drawn:
            self.stream.write("\n")
            self.stream.flush()


def run(args: argparse.Namespace) -> int:
    from dataclasses import replace

    from rehablfd.perception.observe import ObserveParams
    from rehablfd.perception.pipeline import PerceptionConfig, perceive, write_outputs

    # before minutes of processing, not after
    _args.claim_out_files(
        (args.out, args.out.with_suffix(".json")), args.force, inputs=(Path(args.recording),)
    )
    if args.overlay is not None:
        _args.claim_out_files(
            (args.overlay,), args.force, "--overlay", inputs=(Path(args.recording),)
        )
    cfg = PerceptionConfig(
        arm=args.arm,
        backend=args.backend,
        body_frame=args.body_frame,
        shoulder=args.shoulder,
        wrist_from_hand=args.knuckle_wrist,
        trunk_yaw=args.trunk_yaw,
        observe=replace(ObserveParams(), use_hands=not args.no_hands, pose_rate_hz=args.pose_rate),
    )
    from rehablfd.cli.native_logs import filtered_stderr

    bar = None if args.quiet else ProgressBar()
    try:
        with filtered_stderr():
            result = perceive(args.recording, config=cfg, progress=bar, overlay_path=args.overlay)
    finally:
        if bar is not None:
            bar.close()
    csv_path, json_path = write_outputs(result, args.out)
    s = result.stage_ms
    print(
        f"frames: {result.frames} ({result.valid_frames} with the arm and trunk fully seen), "
        f"recording at {result.fps:g} fps"
    )
    print(
        f"limb length L = {result.limb_length_m:.3f} m (upper arm {result.upper_arm_m:.3f} m, "
        f"forearm {result.forearm_m:.3f} m)"
    )
    print(
        "range of motion: "
        + ", ".join(
            f"{k} {v:.1f} deg" if math.isfinite(v) else f"{k} n/a"
            for k, v in result.rom_deg.items()
        )
    )
    for note in result.notes:
        print(f"note: {note}")
    print(
        f"speed: {result.processing_fps:.1f} fps ({result.backend}; per frame: pose {s['pose']:.0f} ms, "
        f"hands {s['hands']:.0f} ms, lift {s['lift']:.1f} ms, read {s['read']:.0f} ms, overlapped)"
    )
    print(f"wrote {csv_path} and {json_path}" + (f" and {args.overlay}" if args.overlay else ""))
    return 0
