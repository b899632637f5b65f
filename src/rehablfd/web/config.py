"""Where the web app keeps its files, and its limits."""

from __future__ import annotations

import os
import secrets
from dataclasses import dataclass
from pathlib import Path

from rehablfd.errors import InputFileError, ParameterError
from rehablfd.store.db import default_db_path

#: an upload larger than this is refused while it streams in [bytes] (a 60 s 640x480 rgbd zip is ~150 MB)
MAX_UPLOAD_BYTES = 512 * 1024 * 1024
#: an archive whose members add up to more than this uncompressed is refused [bytes]
MAX_UNPACKED_BYTES = 4 * 1024 * 1024 * 1024
#: login failures allowed per account name and per client address within LOGIN_WINDOW_S
LOGIN_MAX_FAILURES = 5
LOGIN_WINDOW_S = 300.0


def default_data_dir() -> Path:
    """``$REHAB_DATA`` if set, else the folder of the default session database."""
    env = os.environ.get("REHAB_DATA")
    return Path(env) if env else default_db_path().parent


@dataclass(frozen=True)
class WebConfig:
    """Settings of one server.

    Attributes:
        data_dir: holds ``sessions.sqlite3``, ``uploads/``, ``exercises/``, ``reports/``, ``secret_key``.
        secure_cookies: mark the session cookie ``Secure`` (set when served over TLS, docs/web.md).
        max_upload_bytes: the upload size limit [bytes].
        max_unpacked_bytes: the uncompressed size limit of an uploaded archive [bytes].
        realtime: pace simulated sessions to the wall clock (a therapist watches them live);
            False runs them as fast as the machine can (tests).
        sim_speed: wall-clock pacing factor with ``realtime`` (1 = real time, 2 = twice as fast).
        calibration_repetitions: guided repetitions of a patient's first calibration on the
            simulated patient (``CalibrationConfig.repetitions``; 3 as ``rehab calibrate``).
    """

    data_dir: Path
    secure_cookies: bool = False
    max_upload_bytes: int = MAX_UPLOAD_BYTES
    max_unpacked_bytes: int = MAX_UNPACKED_BYTES
    realtime: bool = True
    sim_speed: float = 1.0
    calibration_repetitions: int = 3

    def __post_init__(self) -> None:
        if self.calibration_repetitions < 1:
            raise ParameterError(
                f"calibration_repetitions: expected >= 1, got {self.calibration_repetitions}"
            )
        if self.max_upload_bytes <= 0 or self.max_unpacked_bytes <= 0:
            raise ParameterError("upload limits: expected positive sizes in bytes")
        if not self.sim_speed > 0:
            raise ParameterError(f"sim_speed: expected > 0, got {self.sim_speed}")

    @property
    def db_path(self) -> Path:
        return self.data_dir / "sessions.sqlite3"

    @property
    def uploads_dir(self) -> Path:
        return self.data_dir / "uploads"

    @property
    def exercises_dir(self) -> Path:
        return self.data_dir / "exercises"

    @property
    def reports_dir(self) -> Path:
        return self.data_dir / "reports"

    def prepare(self) -> None:
        """Create the folders (owner-only: health data)."""
        try:
            for d in (self.data_dir, self.uploads_dir, self.exercises_dir, self.reports_dir):
                d.mkdir(parents=True, exist_ok=True)
                os.chmod(d, 0o700)
        except OSError as exc:
            raise InputFileError(
                f"--data {self.data_dir}: cannot create the data folders ({exc.strerror})"
            ) from None

    def restrict_db(self) -> None:
        """Make the database file owner-only (SQLite gives its WAL and shared-memory files the same mode)."""
        try:
            if self.db_path.exists():
                os.chmod(self.db_path, 0o600)
        except OSError as exc:
            raise InputFileError(
                f"{self.db_path}: cannot make it owner-only ({exc.strerror})"
            ) from None

    def secret_key(self) -> str:
        """The key that signs session cookies: made once, kept owner-only in ``data_dir/secret_key``."""
        path = self.data_dir / "secret_key"
        try:
            if not path.exists():
                fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
                with os.fdopen(fd, "w") as fh:
                    fh.write(secrets.token_urlsafe(48))
            key = path.read_text(encoding="ascii").strip()
        except OSError as exc:
            raise InputFileError(
                f"{path}: cannot read or create the cookie key ({exc.strerror})"
            ) from None
        if len(key) < 32:
            raise InputFileError(
                f"{path}: the cookie key is shorter than 32 characters; delete it to make a new one"
            )
        return key
