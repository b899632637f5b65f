"""The robot flow's tests share the ur_rtde stand-in and the run files with tests/backends."""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "backends"))
