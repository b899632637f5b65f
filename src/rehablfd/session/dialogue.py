"""What the operator is asked and told during a session.

On the robot every step that needs a person (handle unloaded, patient attached, start motion) is an
explicit question; ``--yes`` answers them for scripted runs with no patient attached. A simulated
session (:func:`rehablfd.experiments.session.simulate`) has no operator and asks nothing. No
question is ever asked after the first motion command.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

import numpy as np
from numpy.typing import NDArray

from rehablfd.runtime import SessionResult

Array = NDArray[np.float64]
Ask = Callable[[str], str]
Say = Callable[[str], None]

ZERO_UNLOADED = "Handle UNLOADED (patient not attached)? Zero the F/T sensor"
PATIENT_RELAXED = "Patient's wrist attached and arm relaxed?"
START_MOTION = "START MOTION now? The e-stop must be within reach."
NOT_STARTED = "not started"
DRY_RUN_DONE = "dry run: nothing was sent to the robot"


class Dialogue(Protocol):
    """The operator's side of a session."""

    def say(self, text: str) -> None: ...

    def confirm(self, question: str) -> bool:
        """True only when the operator explicitly agrees."""
        ...


def confirm(ask: Ask, question: str) -> bool:
    """True only for an explicit yes; no answer (end of input) is a no."""
    try:
        answer = ask(f"{question} [y/N] ")
    except EOFError:
        return False
    return answer.strip().lower() in ("y", "yes")


@dataclass(frozen=True)
class Operator:
    """A person at the robot: ``ask`` prompts (``input``), ``say`` prints; ``assume_yes`` (``--yes``)
    answers every question yes without asking."""

    ask: Ask = input
    tell: Say = print
    assume_yes: bool = False

    def say(self, text: str) -> None:
        self.tell(text)

    def confirm(self, question: str) -> bool:
        return self.assume_yes or confirm(self.ask, question)


def twist_table(twists: Array) -> list[str]:
    """The first commands (n, 6) [m/s, rad/s] as lines in mm/s and deg/s."""
    lines = ["    step   vx     vy     vz  [mm/s]   wx     wy     wz  [deg/s]"]
    for i, t in enumerate(twists):
        v, w = t[:3] * 1e3, np.degrees(t[3:])
        lines.append(
            f"    {i:4d} {v[0]:6.1f} {v[1]:6.1f} {v[2]:6.1f}        {w[0]:6.2f} {w[1]:6.2f} {w[2]:6.2f}"
        )
    return lines


def repetition_line(index: int, result: SessionResult) -> str:
    """How repetition ``index`` (0-based) ended, in one line."""
    reason = f": {result.halt_reason}" if result.halt_reason else ""
    return (
        f"repetition {index + 1}: {result.outcome}{reason} "
        f"({result.duration_s:.1f} s, {result.overruns} overruns)"
    )
