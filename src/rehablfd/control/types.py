"""Data that flows through the control step: measurement in, command, state and events out.

Everything here is a frozen dataclass and is expressed in the **body** frame (docs/conventions.md);
the runtime converts readings from the robot base with ``T_base_body`` before calling
:func:`rehablfd.control.step.step` and converts the command back afterwards.

:class:`Measurement` deliberately does **not** validate its fields: the runtime builds one every
2 ms from whatever the robot reports, and a NaN, an infinite value or a wrong shape must reach the
step, which halts with a reason, instead of raising in the real-time loop.

Small vectors inside the state and the diagnostics are plain tuples of floats (immutable, cheap to
build at 500 Hz); the command carries read-only numpy arrays because the runtime rotates it.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass
from enum import Enum
from typing import TYPE_CHECKING, TypeVar

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rehablfd.control.law import chord_tangent, tangent_trust

if TYPE_CHECKING:  # pragma: no cover - typing only
    from rehablfd.learning.reference import ReferencePath

Array = NDArray[np.float64]
Vec3 = tuple[float, float, float]
Quat = tuple[float, float, float, float]

ZERO3: Vec3 = (0.0, 0.0, 0.0)


class Mode(str, Enum):
    """What the controller is doing.

    FORWARD
        Progressing along the path at the force-modulated pace (eq. 4).
    REVERSING
        The force left the corridor: the phase moves back towards the start, along the path
        already travelled. Also covers holding at the start while the force is still outside.
    HALTED
        Latched stop, zero velocity, until :func:`rehablfd.control.step.reset_halt`.
    FINISHED
        The goal ``s_end`` was reached; the command ramps to zero and stays there.
    """

    FORWARD = "forward"
    REVERSING = "reversing"
    HALTED = "halted"
    FINISHED = "finished"


class EventKind(str, Enum):
    """Kinds of :class:`Event`; every mode transition emits one (or more, in this order)."""

    VIOLATION = "violation"  #: force magnitude left the corridor (first violating sample)
    REVERSAL_START = "reversal_start"  #: the phase starts decelerating to move backwards
    REVERSAL_END = "reversal_end"  #: force back inside (with hysteresis) or start reached
    RESUME = "resume"  #: forward progression resumes
    HALT = "halt"  #: latched stop; ``detail`` is the reason
    RESET = "reset"  #: explicit operator reset of a halt took effect
    FINISHED = "finished"  #: the goal phase was reached
    PACE_CAPPED = "pace_capped"  #: κ reached the demonstration's pace (start of an episode)


@dataclass(frozen=True)
class Event:
    """A time-stamped transition.

    Attributes
    ----------
    t : float
        Controller time of the step that emitted it [s] (the measurement clock).
    kind : EventKind
    detail : str
        One line for the session log, with the numbers that caused it.
    """

    t: float
    kind: EventKind
    detail: str = ""


@dataclass(frozen=True)
class Measurement:
    """One sample of the robot at the handle, body frame, SI units (not validated: see module doc).

    Attributes
    ----------
    stamp : float
        Time of the sample on the backend's clock [s].
    position : array_like (3,)
        TCP position [m].
    quaternion : array_like (4,)
        TCP orientation, w-x-y-z.
    force : array_like (3,)
        ``f_ex``, the force the patient applies on the robot [N].
    torque : array_like (3,) or None
        Torque [N m]; recorded, ignored by the law.
    """

    stamp: float
    position: ArrayLike
    quaternion: ArrayLike
    force: ArrayLike
    torque: ArrayLike | None = None


def _frozen(values: ArrayLike) -> Array:
    arr = np.array(values, dtype=float)
    arr.flags.writeable = False
    return arr


_new = object.__new__
_pack3 = struct.Struct("=3d").pack
_from_bytes = np.frombuffer
_T = TypeVar("_T")


def assemble(cls: type[_T], **fields: object) -> _T:
    """Build a frozen dataclass without running its generated ``__init__``.

    The generated ``__init__`` of a frozen dataclass sets each field through
    ``object.__setattr__`` (about 3x slower than one ``__dict__`` update for the state's 17
    fields); the step builds three such objects every 2 ms. Only for the classes of this module,
    which have no ``__post_init__``; the caller passes every field (the tests check that the
    result equals the one built by ``__init__``).
    """
    obj = _new(cls)
    obj.__dict__.update(fields)
    return obj


@dataclass(frozen=True, eq=False)
class Command:
    """A body-frame TCP twist for the next control period.

    Attributes
    ----------
    linear : ndarray (3,)
        Linear velocity [m/s] (read-only).
    angular : ndarray (3,)
        Angular velocity [rad/s], body-frame axes (read-only).
    acceleration : float
        Acceleration the backend should ramp with [m/s²] (``speedL``'s ``a``): ``a_max`` in
        normal operation, the robot's fast-stop deceleration on a halt.
    """

    linear: Array
    angular: Array
    acceleration: float

    @staticmethod
    def make(linear: ArrayLike, angular: ArrayLike, acceleration: float) -> Command:
        """Build a command from any 3-sequences (copied into read-only arrays)."""
        return Command(_frozen(linear), _frozen(angular), float(acceleration))

    @staticmethod
    def zero(acceleration: float) -> Command:
        """Zero twist."""
        return Command.make(ZERO3, ZERO3, acceleration)

    @staticmethod
    def fast(linear: Vec3, angular: Vec3, acceleration: float) -> Command:
        """Hot-path constructor from two 3-tuples: arrays over immutable ``bytes``, read-only by
        construction (about 3x cheaper than ``np.array`` + clearing the writeable flag)."""
        return assemble(
            Command,
            linear=_from_bytes(_pack3(*linear)),
            angular=_from_bytes(_pack3(*angular)),
            acceleration=acceleration,
        )

    def twist(self) -> Array:
        """``(6,)`` array ``(v [m/s], w [rad/s])`` (a new, writeable array)."""
        return np.concatenate((self.linear, self.angular))

    def __eq__(self, other: object) -> bool:
        """Value equality (the generated one would compare arrays with ``==``, which is
        ambiguous)."""
        if not isinstance(other, Command):
            return NotImplemented
        return (
            self.acceleration == other.acceleration
            and bool(np.array_equal(self.linear, other.linear))
            and bool(np.array_equal(self.angular, other.angular))
        )

    __hash__ = None  # type: ignore[assignment]  # mutable-looking arrays: not hashable


@dataclass(frozen=True)
class ControllerState:
    """Everything the step needs from the previous step. Build the first one with
    :func:`initial_state`; never edit one (use the step's output).

    Attributes
    ----------
    t : float
        Controller time [s] on the measurement clock (advanced by ``dt``, re-anchored forward to
        the measurement stamp when the robot's clock runs ahead).
    s : float
        Phase, ``1 -> s_end`` (conventions).
    s_dot : float
        Phase rate [1/s]; ``< 0`` forward.
    mode : Mode
    last_command : Command
        The command sent at the previous step (the acceleration limit is relative to it).
    halt_reason : str
        Why the controller halted; empty unless ``mode is HALTED``.
    last_stamp : float
        Stamp of the last accepted measurement [s] (``-inf`` before the first).
    ref_position, ref_quaternion : tuple
        Cached reference pose ``p(s)`` [m], ``q(s)`` at ``s`` (the path is sampled once a step).
    tangent : tuple
        Forward unit tangent ``u_t`` at ``s`` (last well-defined one where ``dp/ds`` vanishes).
    dp_ds_norm : float
        ``‖dp/ds‖`` at ``s`` [m per unit phase].
    tangent_trust : float
        Below this ``‖dp/ds‖`` the tangent is held, not recomputed [m per unit phase]
        (:func:`rehablfd.control.law.tangent_trust`, set by :func:`initial_state`).
    path_velocity : tuple
        Last reference (secant) velocity along the path [m/s].
    extra_velocity : tuple
        Last orthogonal-admittance + restoring velocity after its own rate limit [m/s].
    violation_steps : int
        FORWARD: consecutive samples outside the corridor (debounce counter); REVERSING: steps
        since the reversal started (for ``min_reversal_s``).
    pace_capped : bool
        The pace was at the demonstration's at the previous step.
    holding_at_start : bool
        REVERSING reached the start with the force still outside: holding still.
    resuming : bool
        FORWARD since a RESUME and the forward pace not yet reached: the pace ramps up at
        ``resume_accel`` (see :func:`rehablfd.control.supervisor.plan_phase`).
    reset_note : str
        Non-empty after an operator reset; the next step emits it as :attr:`EventKind.RESET`.
    n_steps : int
        Steps taken.
    reversals : int
        Reversals started at the same place, within ``BLOCK_PROGRESS_TOL`` of
        ``block_progress`` (for ``max_reversals``).
    block_progress : float
        Progress at which the first of those reversals started (-1 before any).
    stall_s : float
        Time [s] stalled without a break, the sum of the steps' ``dt``: forward below the stall
        pace in a force-paced mode, held at the start, or approaching the start (for
        ``stall_after_s``).
    approaching : bool
        The exercise has not begun: the phase is held at ``s_start`` while the TCP is brought to
        the start pose (:mod:`rehablfd.control.approach`); set by :func:`initial_state`.
    """

    t: float
    s: float
    s_dot: float
    mode: Mode
    last_command: Command
    halt_reason: str
    last_stamp: float
    ref_position: Vec3
    ref_quaternion: Quat
    tangent: Vec3
    dp_ds_norm: float
    tangent_trust: float = 1e-9
    path_velocity: Vec3 = ZERO3
    extra_velocity: Vec3 = ZERO3
    violation_steps: int = 0
    pace_capped: bool = False
    holding_at_start: bool = False
    resuming: bool = False
    reset_note: str = ""
    n_steps: int = 0
    reversals: int = 0
    block_progress: float = -1.0
    stall_s: float = 0.0
    approaching: bool = False


@dataclass(frozen=True)
class Diagnostics:
    """What the session log records each step (NaN where a halted step could not compute it).

    Attributes
    ----------
    phase : float
        The phase ``s`` at which the law was evaluated (the state's ``s`` *before* the step; the
        reference pose, the tangent and the corridor below are at this phase).
    f_t : float
        Tangential effort after the deadband [N] (eq. 2), drives the pace.
    f_t_raw : float
        ``f_ex · u_t`` before the deadband [N].
    f_o : tuple (3,)
        Orthogonal force [N] (eq. 3).
    u_t : tuple (3,)
        Forward unit tangent (eq. 1).
    force_norm : float
        ``‖f_ex‖`` [N], compared with the corridor and the hard limit.
    corridor_lower, corridor_upper : float
        Corridor at ``s`` [N] (``-inf``/``inf`` without a corridor).
    ref_position : tuple (3,)
        ``p(s)`` at ``phase`` [m].
    ref_quaternion : tuple (4,)
        ``q(s)`` at ``phase``.
    progress : float
        ``ln(s_start / s) / ln(s_start / s_end)`` ∈ [0, 1] after the step: the share of the
        demonstration's duration the phase corresponds to (docs/conventions.md).
    kappa : float
        Progression factor ``κ = max(ε_min, ε + γ f_t)`` after the cap (eq. 4); 0 when not forward.
    v_wall : tuple (3,)
        Orthogonal admittance velocity [m/s] (eq. 5), before rate limiting.
    position_error : float
        ``‖p - p(s)‖`` [m] (the tunnel test).
    orientation_error : float
        Angle between the measured and the reference orientation [rad].
    """

    phase: float
    f_t: float
    f_t_raw: float
    f_o: Vec3
    u_t: Vec3
    force_norm: float
    corridor_lower: float
    corridor_upper: float
    ref_position: Vec3
    ref_quaternion: Quat
    progress: float
    kappa: float
    v_wall: Vec3
    position_error: float
    orientation_error: float


@dataclass(frozen=True)
class StepResult:
    """Output of one step: the next state, the command to send, the events, the log record."""

    state: ControllerState
    command: Command
    events: tuple[Event, ...]
    diagnostics: Diagnostics


def initial_state(path: ReferencePath, t0: float, a_max: float = 2.0) -> ControllerState:
    """The state at the start of an exercise: phase at the path's start, at rest, FORWARD.

    Parameters
    ----------
    path : ReferencePath
        The reference the step will be called with (the state caches its pose at ``s``).
    t0 : float
        Stamp of the first measurement [s] on the backend's clock.
    a_max : float
        Ramp acceleration carried by the initial (zero) command [m/s²].

    Notes
    -----
    At ``s = 1`` a DMP starts at rest, so ``dp/ds`` vanishes and eq. 1 is undefined; the tangent
    is taken from a 0.1 mm chord (:func:`rehablfd.control.law.chord_tangent`). The state starts
    ``approaching``: the first steps bring the TCP to the start pose if it is not there
    (:mod:`rehablfd.control.approach`).
    """
    sample = path.sample(path.s_start)
    p = sample.position.tolist()
    q = sample.quaternion.tolist()
    return ControllerState(
        t=float(t0),
        s=float(path.s_start),
        s_dot=0.0,
        mode=Mode.FORWARD,
        last_command=Command.zero(a_max),
        halt_reason="",
        last_stamp=-np.inf,
        ref_position=(p[0], p[1], p[2]),
        ref_quaternion=(q[0], q[1], q[2], q[3]),
        tangent=chord_tangent(path, path.s_start),
        dp_ds_norm=float(np.linalg.norm(sample.dp_ds)),
        tangent_trust=tangent_trust(path),
        approaching=True,
    )
