"""Suite-wide settings.

``REHAB_NO_SKIP=1`` (set by scripts/test.sh, hence by CI) turns any skipped test into a failure of
the run: CI installs every backend, so a skip there means something did not install or render.
"""

from __future__ import annotations

import os

import pytest

os.environ.setdefault("MUJOCO_GL", "egl")

_skipped: list[str] = []


def pytest_runtest_logreport(report: pytest.TestReport) -> None:
    if report.skipped and not hasattr(report, "wasxfail"):  # an xfail is a documented, unmet goal
        _skipped.append(report.nodeid)


def pytest_sessionfinish(session: pytest.Session, exitstatus: int) -> None:
    if os.environ.get("REHAB_NO_SKIP") == "1" and _skipped and exitstatus == 0:
        print(f"\nREHAB_NO_SKIP=1: {len(_skipped)} test(s) were skipped, which CI does not allow:")
        for nodeid in _skipped:
            print(f"  {nodeid}")
        session.exitstatus = 1
