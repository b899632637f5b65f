"""The control law, the modes and the safety supervisor (paper §III-C): pure, no clock, no I/O.

Public API::

    from rehablfd.control import (ControllerParams, Measurement, initial_state, step, reset_halt,
                                  passive, assisted, resistive, mode_from_name)

    state = initial_state(path, t0=reading.stamp)
    result = step(state, measurement, params, path, corridor, dt=CONTROL_PERIOD_S)
    send(result.command); log(result.events, result.diagnostics); state = result.state
"""

from rehablfd.control.modes import (
    ModeParams,
    assisted,
    mode_from_name,
    pace_warning,
    passive,
    resistive,
)
from rehablfd.control.params import CONTROL_PERIOD_S, ControllerParams
from rehablfd.control.step import CorridorLike, reset_halt, step
from rehablfd.control.types import (
    Command,
    ControllerState,
    Diagnostics,
    Event,
    EventKind,
    Measurement,
    Mode,
    StepResult,
    initial_state,
)

__all__ = [
    "CONTROL_PERIOD_S",
    "Command",
    "ControllerParams",
    "ControllerState",
    "CorridorLike",
    "Diagnostics",
    "Event",
    "EventKind",
    "Measurement",
    "Mode",
    "ModeParams",
    "StepResult",
    "assisted",
    "initial_state",
    "mode_from_name",
    "pace_warning",
    "passive",
    "reset_halt",
    "resistive",
    "step",
]
