"""``rehab demo``: see, learn, assist on one machine (:mod:`rehablfd.demo.flow`).

| module | what |
|---|---|
| ``config`` | :class:`DemoConfig`, the patient's straps, the sessions, the paper's figures |
| ``steps`` | render, perceive, learn, calibrate, record a session: each returns a frozen dataclass |
| ``report`` | ``report.html`` and the summary from those results |
| ``flow`` | :func:`run_demo`, the steps in order with progress messages |
"""

from __future__ import annotations

from rehablfd.demo.config import DemoConfig
from rehablfd.demo.flow import run_demo

__all__ = ["DemoConfig", "run_demo"]
