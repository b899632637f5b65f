"""The ``rgbd-folder/1`` recording format: reader and writer.

Layout (docs/perception_data.md)::

    NAME/meta.json        {"format": "rgbd-folder/1", "fps": 10.0, "depth_scale_m": 0.001,
                           "depth_aligned_to_color": true, "frames": 50,
                           "intrinsics": {"width": 640, "height": 480, "fx": 615.0,
                                          "fy": 615.0, "cx": 320.0, "cy": 240.0}}
    NAME/color/000000.jpg 8-bit RGB, .jpg or .png
    NAME/depth/000000.png 16-bit single-channel PNG, depth along the optical axis in units of
                          ``depth_scale_m``; 0 = no data

Frame ``i`` has timestamp ``i / fps`` [s]. Optional ``meta.json`` key ``timestamps`` (a list of
``frames`` floats [s]) overrides that.

Refused at opening, naming the field or the file: intrinsics no camera has
(:func:`~rehablfd.perception.frames_io.check_intrinsics`), ``fps`` outside :data:`FPS_RANGE`,
``depth_scale_m`` outside :data:`DEPTH_SCALE_RANGE_M`, a missing frame, and an image that does not
end as its format requires (a JPEG without its end-of-image marker after the last scan, a PNG
without its ``IEND`` chunk: a truncated file, which OpenCV would decode with the missing part grey).
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterable, Iterator, Sequence
from pathlib import Path
from typing import Any, Self

import numpy as np
from numpy.typing import NDArray

from rehablfd.errors import InputFileError, ParameterError
from rehablfd.perception.frames_io import Intrinsics, RGBDFrame, check_intrinsics

FORMAT = "rgbd-folder/1"
_COLOR_SUFFIXES = (".jpg", ".jpeg", ".png")
_UINT16_MAX = 65535
#: frame rates [Hz] an RGB-D camera records at
FPS_RANGE = (1.0, 1000.0)
#: depth units [m] of a 16-bit depth image: 10 µm (0.65 m range) .. 1 cm (655 m)
DEPTH_SCALE_RANGE_M = (1e-5, 0.01)
#: bytes read from the end of an image to find its end marker (a writer's trailing padding)
_TAIL_BYTES = 4096
_PNG_IEND = b"IEND\xaeB`\x82"  # the IEND chunk's type and CRC, the last 8 bytes of a PNG
_PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
_JPEG_SOI, _JPEG_SOS, _JPEG_EOI = b"\xff\xd8", b"\xff\xda", b"\xff\xd9"


def _cv2() -> Any:
    import cv2  # opencv is part of the perception extra

    return cv2


def _frame_list(numbers: Sequence[int], limit: int = 8) -> str:
    """Name frames compactly: ``3, 4, 9`` or ``3, 4, 9, ... (12 in all)``."""
    shown = ", ".join(str(n) for n in numbers[:limit])
    return shown if len(numbers) <= limit else f"{shown}, ... ({len(numbers)} in all)"


def _require(meta: dict[str, Any], key: str, kind: type | tuple[type, ...], where: Path) -> Any:
    if key not in meta:
        raise InputFileError(f"{where}: missing key {key!r}")
    value = meta[key]
    if isinstance(value, bool) and kind is not bool or not isinstance(value, kind):
        raise InputFileError(f"{where}: key {key!r} has the wrong type ({type(value).__name__})")
    return value


def _parse_intrinsics(raw: Any, where: Path) -> Intrinsics:
    if not isinstance(raw, dict):
        raise InputFileError(f"{where}: 'intrinsics' must be an object")
    num = (int, float)
    width = _require(raw, "width", int, where)
    height = _require(raw, "height", int, where)
    vals = {k: float(_require(raw, k, num, where)) for k in ("fx", "fy", "cx", "cy")}
    intr = Intrinsics(width=width, height=height, **vals)
    try:
        check_intrinsics(intr)
    except ParameterError as exc:
        raise InputFileError(f"{where}: {exc}") from None
    return intr


def image_truncated(path: Path) -> bool:
    """Whether the image file lacks the end its format requires: a PNG's ``IEND`` chunk, a JPEG's
    end-of-image marker (FFD9) after its last start-of-scan (FFDA). Neither marker can occur inside
    a JPEG's entropy-coded data (an FF byte there is followed by 00 or a restart marker), so a file
    cut inside the last scan has none. Only the last :data:`_TAIL_BYTES` are read."""
    try:
        with path.open("rb") as fh:
            head = fh.read(8)
            size = fh.seek(0, 2)
            fh.seek(max(0, size - _TAIL_BYTES))
            tail = fh.read()
    except OSError:
        return True
    if len(head) < len(_PNG_SIGNATURE) and (
        _PNG_SIGNATURE.startswith(head) or _JPEG_SOI.startswith(head)
    ):
        return True  # empty, or cut inside the signature
    if head.startswith(_PNG_SIGNATURE):
        return _PNG_IEND not in tail
    if head.startswith(_JPEG_SOI):
        sos = tail.rfind(_JPEG_SOS)
        return tail.find(_JPEG_EOI, max(sos + 2, 0)) < 0
    return False  # another format: left to the decoder


def read_meta(folder: Path) -> dict[str, Any]:
    """Read and validate ``meta.json``; return it with ``intrinsics`` parsed to :class:`Intrinsics`."""
    where = folder / "meta.json"
    try:
        meta = json.loads(where.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise InputFileError(f"{folder}: not an {FORMAT} folder (no meta.json)") from None
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise InputFileError(f"{where}: not valid JSON ({exc})") from None
    except RecursionError:
        raise InputFileError(
            f"{where}: not valid meta.json (JSON nested too deeply to read)"
        ) from None
    if not isinstance(meta, dict):
        raise InputFileError(f"{where}: expected a JSON object")
    fmt = meta.get("format")
    if fmt != FORMAT:
        raise InputFileError(f"{where}: format {fmt!r} is not supported; expected {FORMAT!r}")
    fps = float(_require(meta, "fps", (int, float), where))
    scale = float(_require(meta, "depth_scale_m", (int, float), where))
    n = _require(meta, "frames", int, where)
    aligned = _require(meta, "depth_aligned_to_color", bool, where)
    if not (math.isfinite(fps) and FPS_RANGE[0] <= fps <= FPS_RANGE[1]):
        raise InputFileError(
            f"{where}: fps {fps!r} is not a camera's frame rate "
            f"(expected {FPS_RANGE[0]:g}..{FPS_RANGE[1]:g} Hz)"
        )
    if not (math.isfinite(scale) and DEPTH_SCALE_RANGE_M[0] <= scale <= DEPTH_SCALE_RANGE_M[1]):
        raise InputFileError(
            f"{where}: depth_scale_m {scale!r} is not a depth unit "
            f"(expected {DEPTH_SCALE_RANGE_M[0]:g}..{DEPTH_SCALE_RANGE_M[1]:g} m)"
        )
    if n < 1:
        raise InputFileError(f"{where}: 'frames' must be at least 1, got {n}")
    if not aligned:
        raise InputFileError(
            f"{where}: depth is not aligned to colour (depth_aligned_to_color=false); "
            "align it first (e.g. record with rs.align) — this reader does not re-project depth"
        )
    out = dict(meta)
    out.update(
        fps=fps, depth_scale_m=scale, intrinsics=_parse_intrinsics(meta.get("intrinsics"), where)
    )
    stamps = meta.get("timestamps")
    if stamps is not None:
        if not isinstance(stamps, list) or len(stamps) != n:
            raise InputFileError(f"{where}: 'timestamps' must be a list of {n} numbers")
        arr = np.asarray(stamps, dtype=float)
        if not np.all(np.isfinite(arr)) or np.any(np.diff(arr) <= 0):
            raise InputFileError(f"{where}: 'timestamps' must be finite and strictly increasing")
        out["timestamps"] = arr
    return out


def _color_path(folder: Path, index: int) -> Path | None:
    for suffix in _COLOR_SUFFIXES:
        p = folder / "color" / f"{index:06d}{suffix}"
        if p.is_file():
            return p
    return None


class FolderReader:
    """Reader for an ``rgbd-folder/1`` recording (implements ``RecordingReader``).

    The constructor checks ``meta.json`` and that every colour and depth file is present and
    complete (naming the missing frames, or the first truncated file: :func:`image_truncated`);
    each image's size and bit depth are checked when it is read, so a corrupt file raises
    :class:`InputFileError` naming that frame.

    Parameters
    ----------
    folder
        The recording folder.
    """

    def __init__(self, folder: str | Path) -> None:
        self.folder = Path(folder)
        meta = read_meta(self.folder)
        self.intrinsics: Intrinsics = meta["intrinsics"]
        self.fps: float = meta["fps"]
        self.n_frames: int | None = int(meta["frames"])
        self.depth_scale_m: float = meta["depth_scale_m"]
        self._timestamps: NDArray[np.float64] | None = meta.get("timestamps")
        self._color_paths = self._check_files()
        self._closed = False

    def _check_files(self) -> list[Path]:
        n = int(self.n_frames or 0)
        colors = [_color_path(self.folder, i) for i in range(n)]
        missing_c = [i for i, p in enumerate(colors) if p is None]
        missing_d = [i for i in range(n) if not (self.folder / "depth" / f"{i:06d}.png").is_file()]
        problems = []
        if missing_c:
            problems.append(f"colour missing for frames {_frame_list(missing_c)}")
        if missing_d:
            problems.append(f"depth missing for frames {_frame_list(missing_d)}")
        if problems:
            raise InputFileError(
                f"{self.folder}: meta.json announces {n} frames but " + "; ".join(problems)
            )
        found = [p for p in colors if p is not None]
        for i, (color, depth) in enumerate(
            zip(found, (self.folder / "depth" / f"{i:06d}.png" for i in range(n)))
        ):
            for kind, path in (("colour", color), ("depth", depth)):
                if image_truncated(path):
                    raise InputFileError(
                        f"{path}: frame {i}: {kind} image truncated (it does not end with "
                        "its format's end marker); copy or export the recording again"
                    )
        return found

    def timestamp(self, index: int) -> float:
        """Time of frame ``index`` [s] from the start of the recording."""
        if self._timestamps is not None:
            return float(self._timestamps[index])
        return index / self.fps

    def read_frame(self, index: int) -> RGBDFrame:
        """Read and check frame ``index`` (0-based)."""
        n = int(self.n_frames or 0)
        if not 0 <= index < n:
            raise ParameterError(f"{self.folder}: frame {index} out of range 0..{n - 1}")
        color = self._read_color(index)
        depth = self._read_depth(index)
        return RGBDFrame(index=index, timestamp=self.timestamp(index), color=color, depth=depth)

    def _read_color(self, index: int) -> NDArray[np.uint8]:
        cv2 = _cv2()
        path = self._color_paths[index]
        img = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
        if img is None:
            raise InputFileError(f"{path}: frame {index}: colour image unreadable or corrupt")
        if img.dtype != np.uint8:
            raise InputFileError(f"{path}: frame {index}: colour must be 8-bit, got {img.dtype}")
        if img.ndim == 3 and img.shape[2] == 4:
            img = img[:, :, :3]
        if img.ndim != 3 or img.shape[2] != 3:
            raise InputFileError(
                f"{path}: frame {index}: colour must be 3-channel RGB, got shape {img.shape}"
            )
        self._check_size(path, index, img.shape[:2])
        return np.ascontiguousarray(img[:, :, ::-1])

    def _read_depth(self, index: int) -> NDArray[np.float32]:
        cv2 = _cv2()
        path = self.folder / "depth" / f"{index:06d}.png"
        img = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
        if img is None:
            raise InputFileError(f"{path}: frame {index}: depth image unreadable or corrupt")
        if img.dtype != np.uint16 or img.ndim != 2:
            raise InputFileError(
                f"{path}: frame {index}: depth must be a 16-bit single-channel PNG, "
                f"got {img.dtype} with shape {img.shape}"
            )
        self._check_size(path, index, img.shape)
        return (img.astype(np.float32) * np.float32(self.depth_scale_m)).astype(np.float32)

    def _check_size(self, path: Path, index: int, shape: tuple[int, ...]) -> None:
        want = (self.intrinsics.height, self.intrinsics.width)
        if tuple(shape) != want:
            raise InputFileError(
                f"{path}: frame {index}: image is {shape[1]}x{shape[0]} but meta.json says "
                f"{want[1]}x{want[0]}"
            )

    def __iter__(self) -> Iterator[RGBDFrame]:
        if self._closed:
            raise InputFileError(f"{self.folder}: reader is closed")
        for i in range(int(self.n_frames or 0)):
            yield self.read_frame(i)

    def __len__(self) -> int:
        return int(self.n_frames or 0)

    def close(self) -> None:
        self._closed = True

    def __enter__(self) -> Self:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def write_rgbd_folder(
    folder: str | Path,
    frames: Iterable[RGBDFrame],
    intrinsics: Intrinsics,
    fps: float,
    *,
    depth_scale_m: float = 0.001,
    color_format: str = "png",
    jpeg_quality: int = 95,
    extra_meta: dict[str, Any] | None = None,
) -> Path:
    """Write frames as an ``rgbd-folder/1`` recording and return the folder.

    Depth [m] is rounded to the nearest multiple of ``depth_scale_m`` (values beyond the 16-bit
    range become 0 = no data). ``meta.json`` is written last, so a folder without it is an
    interrupted write.

    Parameters
    ----------
    folder
        Output folder; created, must be empty or absent.
    frames
        The frames, in order, with ``index`` 0, 1, ...; colour RGB uint8 (H, W, 3), depth float (H, W) [m].
    intrinsics
        Colour intrinsics (depth is aligned to colour).
    fps
        Nominal frame rate [Hz].
    depth_scale_m
        Depth unit of the PNGs [m].
    color_format
        ``"png"`` (lossless) or ``"jpg"``.
    jpeg_quality
        JPEG quality 1..100 when ``color_format == "jpg"``.
    extra_meta
        Extra keys merged into ``meta.json`` (e.g. ``{"source": "synthetic"}``).
    """
    cv2 = _cv2()
    if color_format not in ("png", "jpg"):
        raise ParameterError(f"color_format must be 'png' or 'jpg', got {color_format!r}")
    if not (fps > 0 and depth_scale_m > 0):
        raise ParameterError(f"fps and depth_scale_m must be positive, got {fps}, {depth_scale_m}")
    out = Path(folder)
    if out.exists() and any(out.iterdir()):
        raise ParameterError(f"{out}: output folder exists and is not empty")
    (out / "color").mkdir(parents=True, exist_ok=True)
    (out / "depth").mkdir(parents=True, exist_ok=True)
    shape = (intrinsics.height, intrinsics.width)
    params = [cv2.IMWRITE_JPEG_QUALITY, int(jpeg_quality)] if color_format == "jpg" else []
    n = 0
    for expected, frame in enumerate(frames):
        if frame.index != expected:
            raise ParameterError(
                f"frames must be numbered 0, 1, ...; got {frame.index} at position {expected}"
            )
        if frame.color.shape != shape + (3,) or frame.color.dtype != np.uint8:
            raise ParameterError(
                f"frame {expected}: colour must be uint8 {shape + (3,)}, got {frame.color.dtype} {frame.color.shape}"
            )
        if frame.depth.shape != shape:
            raise ParameterError(
                f"frame {expected}: depth must have shape {shape}, got {frame.depth.shape}"
            )
        cv2.imwrite(
            str(out / "color" / f"{expected:06d}.{color_format}"), frame.color[:, :, ::-1], params
        )
        cv2.imwrite(
            str(out / "depth" / f"{expected:06d}.png"), depth_to_uint16(frame.depth, depth_scale_m)
        )
        n += 1
    if n == 0:
        raise ParameterError("no frames to write")
    meta: dict[str, Any] = {
        "format": FORMAT,
        "fps": float(fps),
        "depth_scale_m": float(depth_scale_m),
        "depth_aligned_to_color": True,
        "frames": n,
        "intrinsics": {
            "width": intrinsics.width,
            "height": intrinsics.height,
            "fx": intrinsics.fx,
            "fy": intrinsics.fy,
            "cx": intrinsics.cx,
            "cy": intrinsics.cy,
        },
    }
    meta.update(extra_meta or {})
    (out / "meta.json").write_text(json.dumps(meta, indent=2) + "\n", encoding="utf-8")
    return out


def depth_to_uint16(depth_m: NDArray[np.floating], depth_scale_m: float) -> NDArray[np.uint16]:
    """Quantise depth [m] to integer units of ``depth_scale_m``; NaN, <= 0 and out-of-range -> 0."""
    d = np.asarray(depth_m, dtype=np.float64) / depth_scale_m
    d = np.where(np.isfinite(d), np.rint(d), 0.0)
    d[(d < 0) | (d > _UINT16_MAX)] = 0
    return d.astype(np.uint16)
