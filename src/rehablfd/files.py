"""Reading the project's files: versioned JSON documents (registration, calibration, hand-eye),
and the content hash that ties a calibration to the exercise file it was made for."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path
from typing import Any

from rehablfd.errors import InputFileError


def read_versioned_json(path: str | Path, fmt: str, version: int, what: str) -> dict[str, Any]:
    """The JSON object in ``path`` after checking its ``format`` and ``version`` fields.

    Every problem is an :class:`InputFileError` naming ``what`` (e.g. ``"registration"``), the
    path and the field: unreadable file, invalid JSON, another format, another version.
    """
    try:
        doc = json.loads(Path(path).read_text(encoding="utf-8"))
    except OSError as exc:
        raise InputFileError(f"{what} {path}: cannot read ({exc.strerror})") from exc
    except json.JSONDecodeError as exc:
        raise InputFileError(
            f"{what} {path}: not valid JSON (truncated or edited?) at line {exc.lineno}"
        ) from None
    except RecursionError:
        raise InputFileError(
            f"{what} {path}: not a {what} file (JSON nested too deeply to read)"
        ) from None
    except UnicodeDecodeError as exc:
        raise InputFileError(
            f"{what} {path}: not a UTF-8 text file (byte {exc.start}: {exc.reason}); "
            f"expected the {what} JSON"
        ) from None
    if not isinstance(doc, dict) or doc.get("format") != fmt:
        got = doc.get("format") if isinstance(doc, dict) else type(doc).__name__
        raise InputFileError(f"{what} {path}: field 'format': expected '{fmt}', got {got!r}")
    if doc.get("version") != version:
        raise InputFileError(
            f"{what} {path}: field 'version': this rehab-lfd reads version {version}, "
            f"the file is version {doc.get('version')!r}"
        )
    return doc


def file_sha256(path: str | Path) -> str:
    """SHA-256 (hex) of a file's bytes."""
    try:
        return hashlib.sha256(Path(path).read_bytes()).hexdigest()
    except OSError as exc:
        raise InputFileError(f"{path}: cannot read ({exc.strerror})") from exc
