"""MuJoCo, or a :class:`~rehablfd.errors.MissingDependencyError` that says how to install it."""

from __future__ import annotations

from rehablfd.errors import MissingDependencyError

try:
    import mujoco
except ImportError as exc:  # pragma: no cover - exercised only without the sim extra
    raise MissingDependencyError(
        "the simulation needs MuJoCo: pip install 'rehab-lfd[sim]' (mujoco==4.0.1)"
    ) from exc

__all__ = ["mujoco"]
