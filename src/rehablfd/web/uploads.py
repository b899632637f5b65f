"""Uploaded recordings, handled as hostile input.

* **Size**: the body is streamed to disk and refused as soon as it passes the limit (and at once
  when its ``Content-Length`` says it will).
* **Type by content**: the first bytes decide (zip ``PK\\x03\\x04``, ROS1 bag ``#ROSBAG V2.0``,
  SQLite ``SQLite format 3\\0`` for a ROS2 ``.db3``); the file's name is only shown, never trusted.
* **No path from the upload touches the filesystem**: files are stored under names this module
  makes (``recording.zip``, ``recording.bag``, ``rgbd/color/000012.jpg``...).
* **Archives**: every member is checked before anything is extracted: no absolute path, no
  ``..``, no link, no device; the member count, the declared uncompressed total and each member's
  compression ratio are bounded (a zip bomb), and the bytes actually inflated are counted again
  while extracting (a header may lie). Only the ``rgbd-folder/1`` files are extracted
  (``meta.json``, ``color/N.jpg|png``, ``depth/N.png``), under an optional single top folder.

Every refusal is an :class:`UploadError` with a one-line message for the page; the upload's own
folder is removed and nothing already stored is touched.
"""

from __future__ import annotations

import re
import shutil
import stat
import zipfile
from collections.abc import AsyncIterator
from pathlib import Path, PurePosixPath

from rehablfd.errors import InputFileError

#: magic bytes -> recording kind (rehablfd.store.clinic.RECORDING_KINDS)
MAGIC: tuple[tuple[bytes, str], ...] = (
    (b"PK\x03\x04", "rgbd-zip"),
    (b"#ROSBAG V2.0", "bag"),
    (b"SQLite format 3\x00", "db3"),
)
STORED_NAME = {"rgbd-zip": "recording.zip", "bag": "recording.bag", "db3": "recording.db3"}
#: most members an archive may hold (a 10 min recording at 30 fps is 36 000 images)
MAX_MEMBERS = 40_000
#: largest compression ratio of one member (JPEG and PNG hardly compress; 16-bit depth PNGs ~1)
MAX_RATIO = 100.0
_FRAME_NAME = re.compile(r"^[0-9]{1,9}\.(jpg|jpeg|png)$")
_CHUNK = 1 << 20


class UploadError(InputFileError):
    """An upload refused; the message is one line for the page."""


def kind_from_magic(head: bytes) -> str:
    for magic, kind in MAGIC:
        if head.startswith(magic):
            return kind
    raise UploadError(
        "not a recording: expected a zip of an rgbd-folder/1 recording, a RealSense .bag or "
        "a ROS2 .db3 (checked by content, not by the file's name)"
    )


async def receive(
    chunks: AsyncIterator[bytes], folder: Path, max_bytes: int, declared: int | None
) -> tuple[Path, str]:
    """Stream an upload into ``folder`` (which it creates); returns (stored file, kind)."""
    if declared is not None and declared > max_bytes:
        raise UploadError(
            f"upload too large: {declared / 1e6:.1f} MB, the limit is {max_bytes / 1e6:.0f} MB"
        )
    folder.mkdir(parents=True, exist_ok=False)
    part = folder / "upload.part"
    size = 0
    head = b""
    with part.open("wb") as fh:
        async for chunk in chunks:
            size += len(chunk)
            if size > max_bytes:
                raise UploadError(
                    f"upload too large: more than the limit of {max_bytes / 1e6:.0f} MB"
                )
            if len(head) < 16:
                head = (head + chunk)[:16]
            fh.write(chunk)
    if size == 0:
        raise UploadError("empty upload: choose a recording file")
    kind = kind_from_magic(head)
    stored = folder / STORED_NAME[kind]
    part.rename(stored)
    return stored, kind


def _member_target(name: str) -> PurePosixPath | None:
    """Where an archive member goes inside the rgbd folder, None to skip it; UploadError if unsafe."""
    if "\\" in name or name.startswith("/") or re.match(r"^[A-Za-z]:", name) or "\x00" in name:
        raise UploadError(f"archive refused: member {name[:80]!r} has an absolute or foreign path")
    parts = [p for p in PurePosixPath(name).parts if p not in ("", ".")]
    if ".." in parts:
        raise UploadError(f"archive refused: member {name[:80]!r} points outside the archive (..)")
    if parts and parts[0] == "__MACOSX":
        return None
    if (
        len(parts) >= 2
        and parts[-2] in ("color", "depth")
        and _FRAME_NAME.match(parts[-1])
        and len(parts) <= 4
    ):
        return PurePosixPath(parts[-2], parts[-1])
    if parts and parts[-1] == "meta.json" and len(parts) <= 2:
        return PurePosixPath("meta.json")
    return None


def check_archive(
    zf: zipfile.ZipFile, max_unpacked: int
) -> list[tuple[zipfile.ZipInfo, PurePosixPath]]:
    """The members to extract and where, after the checks of the module docstring."""
    infos = zf.infolist()
    if len(infos) > MAX_MEMBERS:
        raise UploadError(f"archive refused: {len(infos)} members, more than {MAX_MEMBERS}")
    total = 0
    plan: list[tuple[zipfile.ZipInfo, PurePosixPath]] = []
    tops: set[str] = set()
    for info in infos:
        kind = stat.S_IFMT(info.external_attr >> 16)  # 0: no Unix type recorded (a plain file)
        if kind not in (0, stat.S_IFREG, stat.S_IFDIR):
            raise UploadError(
                f"archive refused: member {info.filename[:80]!r} is a link or a device"
            )
        if info.flag_bits & 0x1:
            raise UploadError("archive refused: encrypted members")
        target = _member_target(info.filename)
        if info.is_dir() or target is None:
            continue
        total += info.file_size
        if total > max_unpacked:
            raise UploadError(
                f"archive refused: more than {max_unpacked / 1e9:.1f} GB uncompressed"
            )
        if (
            info.compress_size
            and info.file_size / info.compress_size > MAX_RATIO
            and info.file_size > _CHUNK
        ):
            raise UploadError(
                f"archive refused: member {info.filename[:80]!r} inflates "
                f"{info.file_size / info.compress_size:.0f}x (a zip bomb?)"
            )
        parts = PurePosixPath(info.filename).parts
        tops.add(parts[0] if len(parts) > len(target.parts) else "")
        plan.append((info, target))
    if not any(t == PurePosixPath("meta.json") for _, t in plan):
        raise UploadError(
            "archive refused: no meta.json; expected a zip of one rgbd-folder/1 recording "
            "(meta.json, color/, depth/)"
        )
    if len(tops) > 1:
        raise UploadError("archive refused: it holds more than one recording folder")
    if len({t for _, t in plan}) != len(plan):
        raise UploadError("archive refused: the same frame appears twice")
    return plan


def extract_rgbd_zip(archive: Path, dest: Path, max_unpacked: int) -> Path:
    """Extract the recording of ``archive`` into ``dest`` (created); returns ``dest``."""
    try:
        with zipfile.ZipFile(archive) as zf:
            plan = check_archive(zf, max_unpacked)
            dest.mkdir(parents=True, exist_ok=False)
            (dest / "color").mkdir()
            (dest / "depth").mkdir()
            written = 0
            for info, target in plan:
                with zf.open(info) as src, (dest / target).open("wb") as out:
                    while block := src.read(_CHUNK):
                        written += len(block)
                        if written > max_unpacked:
                            raise UploadError(
                                f"archive refused: more than {max_unpacked / 1e9:.1f} GB "
                                "uncompressed (the headers understated it)"
                            )
                        out.write(block)
    except (zipfile.BadZipFile, zipfile.LargeZipFile, NotImplementedError, EOFError) as exc:
        shutil.rmtree(dest, ignore_errors=True)
        raise UploadError(f"archive refused: not a readable zip ({exc})") from None
    except UploadError:
        shutil.rmtree(dest, ignore_errors=True)
        raise
    return dest
