"""The session core's layering: every import (at module level or inside a function) of the runtime,
the registration, the store and the session points downward (docs: README, "Architecture")."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[2] / "src" / "rehablfd"

#: package (or module) -> the rehablfd packages it must never import
FORBIDDEN = {
    "runtime": {"store", "session", "experiments", "analysis", "report", "cli", "web", "demo"},
    "registration": {"runtime", "session", "experiments", "store", "cli", "web"},
    "backends": {"runtime", "session", "experiments", "store", "cli", "web"},
    "store": {"session", "experiments", "cli", "web"},
    "session": {"experiments", "store", "cli", "web", "demo"},
    "experiments/placement.py": {"experiments.session"},
}


def _imports(path: Path) -> set[str]:
    """The ``rehablfd.*`` modules ``path`` imports, without the ``rehablfd.`` prefix."""
    out: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names = [node.module] + [f"{node.module}.{a.name}" for a in node.names]
        elif isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        else:
            continue
        out |= {n.removeprefix("rehablfd.") for n in names if n.startswith("rehablfd.")}
    return out


@pytest.mark.parametrize("where", sorted(FORBIDDEN))
def test_no_upward_import(where):
    root = SRC / where
    files = [root] if root.suffix == ".py" else sorted(root.rglob("*.py"))
    assert files, f"{where}: nothing to check"
    bad = [f"{f.relative_to(SRC)} imports rehablfd.{m}" for f in files for m in sorted(_imports(f))
           if any(m == p or m.startswith(p + ".") for p in FORBIDDEN[where])]
    assert bad == []


def test_robot_session_is_gone():
    assert not (SRC / "robot_session.py").exists()
    everything = [m for f in SRC.rglob("*.py") for m in _imports(f)]
    assert not [m for m in everything if m.startswith("robot_session")]
