"""The runtime: the 500 Hz loop between a backend and ``control.step``, and the log it writes.

* :mod:`~rehablfd.runtime.loop` — :func:`run_session`, the one loop for every backend
* :mod:`~rehablfd.runtime.log` — the log's columns, :class:`ModeCode`, :class:`Outcome`
* :mod:`~rehablfd.runtime.convert` — base ↔ body frame through the registration
* :mod:`~rehablfd.runtime.clock` — the time each step integrates
"""

from rehablfd.runtime.clock import MAX_STEP_PERIODS, MIN_STEP_PERIODS, StepClock
from rehablfd.runtime.convert import BodyFrameConverter
from rehablfd.runtime.log import LOG_COLUMNS, ModeCode, Outcome, log_row
from rehablfd.runtime.loop import (
    OPERATOR_STOP,
    FrozenWrenchWatch,
    LogSink,
    SessionResult,
    SessionSetup,
    StepHook,
    StopPoll,
    run_session,
)

__all__ = [
    "LOG_COLUMNS",
    "MAX_STEP_PERIODS",
    "MIN_STEP_PERIODS",
    "OPERATOR_STOP",
    "BodyFrameConverter",
    "FrozenWrenchWatch",
    "LogSink",
    "ModeCode",
    "Outcome",
    "SessionResult",
    "SessionSetup",
    "StepClock",
    "StepHook",
    "StopPoll",
    "log_row",
    "run_session",
]
