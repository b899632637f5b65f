"""Recording readers: one interface (:class:`~rehablfd.perception.frames_io.RecordingReader`) for
every RGB-D source, and :func:`open_recording` that picks the reader from the path.

| source | reader | path |
|---|---|---|
| ``rgbd-folder/1`` (docs/perception_data.md) | :class:`FolderReader` | a folder holding ``meta.json`` |
| Intel RealSense recording (ROS1 ``.bag`` / ROS2 ``.db3``) | :class:`RealSenseReader` | ``*.bag``, ``*.db3`` |
| live Intel RealSense D435 (untested: no camera here) | :class:`LiveRealSense` | ``live``, ``realsense://`` or ``realsense://SERIAL`` |

Every reader yields :class:`~rehablfd.perception.frames_io.RGBDFrame` with RGB colour and depth in
metres along the optical axis, aligned to the colour image; the camera frame is OpenCV's (x right,
y down, z forward). Problems with a file are raised as :class:`~rehablfd.errors.InputFileError`
naming the file and the frame numbers.
"""

from __future__ import annotations

from pathlib import Path

from rehablfd.errors import InputFileError
from rehablfd.perception.folder_format import FolderReader, write_rgbd_folder
from rehablfd.perception.frames_io import RecordingReader
from rehablfd.perception.realsense_io import RealSenseReader
from rehablfd.perception.realsense_live import LiveRealSense

__all__ = [
    "FolderReader",
    "LiveRealSense",
    "RealSenseReader",
    "open_recording",
    "write_rgbd_folder",
]

_LIVE_PREFIX = "realsense://"


def open_recording(path: str | Path) -> RecordingReader:
    """Open an RGB-D recording and return the reader that fits it.

    Parameters
    ----------
    path
        A folder in ``rgbd-folder/1`` format (holding ``meta.json``), a RealSense ``.bag`` or
        ``.db3`` file, or ``"live"`` / ``"realsense://"`` / ``"realsense://SERIAL"`` for a
        connected camera.

    Raises
    ------
    InputFileError
        The path does not exist or is of no known kind.
    """
    text = str(path)
    if text == "live" or text.startswith(_LIVE_PREFIX):
        serial = text[len(_LIVE_PREFIX) :] if text.startswith(_LIVE_PREFIX) else ""
        return LiveRealSense(serial=serial or None)
    p = Path(path)
    if p.is_dir():
        if not (p / "meta.json").is_file():
            raise InputFileError(
                f"{p}: a folder recording needs meta.json (format rgbd-folder/1); none found"
            )
        return FolderReader(p)
    if not p.exists():
        raise InputFileError(f"{p}: no such file or folder")
    if p.suffix.lower() in (".bag", ".db3"):
        return RealSenseReader(p)
    raise InputFileError(
        f"{p}: unknown recording type {p.suffix!r}; expected an rgbd-folder/1 folder, "
        "a RealSense .bag or .db3 file, or 'live'"
    )
