"""Controller parameters: the law's gains, the supervisor's thresholds, the command limits.

Validated once, here, when constructed (a :class:`ParameterError` names the field); the step then
trusts them. Defaults are the paper's values where it gives one (``A_stiff = 0.001 I``, 2 N
deadband, 50 N hard limit, 2 m/s² UR5e acceleration) and conservative choices otherwise, each
with its rationale in the field's description and in docs/control.md.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

from rehablfd.control.modes import F_T_MAX_DEFAULT, ModeParams, pace_warning
from rehablfd.errors import ParameterError

Vec3 = tuple[float, float, float]

#: the control period [s]: the runtime's loop, the simulation's and the emulated UR5e's servo
#: run at 500 Hz, the paper's rate and the UR5e's RTDE rate
CONTROL_PERIOD_S = 0.002
#: the hard force limit may be lowered, never raised above the paper's 50 N
HALT_FORCE_CEILING_N = 50.0
#: the UR5e's Cartesian acceleration, the basis of the paper's passivity envelope [m/s²]
A_MAX_CEILING = 2.0
#: 40 N at 4 Hz: the paper's largest intentional force at the top of voluntary motion [N Hz]
VOLUNTARY_ENVELOPE_NHZ = 160.0
#: most reversals one exercise may make before the supervisor halts (``max_reversals``)
MAX_REVERSALS_CEILING = 100
#: the approach to the start pose ends within 1 mm of it (``start_tol_m``)
DEFAULT_START_TOL_M = 1e-3


def _num(name: str, value: object, lo: float, hi: float, lo_open: bool = False) -> float:
    """``value`` as a finite float in ``[lo, hi]`` (``(lo, hi]`` if ``lo_open``) or raise."""
    try:
        v = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError) as exc:
        raise ParameterError(f"{name}: expected a number, got {value!r}") from exc
    if not math.isfinite(v):
        raise ParameterError(f"{name}: must be finite, got {v}")
    below = v <= lo if lo_open else v < lo
    if below or v > hi:
        left = "(" if lo_open else "["
        raise ParameterError(f"{name}: must be in {left}{lo:g}, {hi:g}], got {v:g}")
    return v


def _vec3(name: str, value: object, lo: float, hi: float) -> Vec3:
    """A scalar (isotropic) or 3-sequence as a tuple of finite floats in ``[lo, hi]``."""
    if isinstance(value, (int, float)):
        v = _num(name, value, lo, hi)
        return (v, v, v)
    try:
        items = [float(x) for x in value]  # type: ignore[attr-defined]
    except (TypeError, ValueError) as exc:
        raise ParameterError(
            f"{name}: expected a number or 3 numbers (the diagonal), got {value!r}"
        ) from exc
    if len(items) != 3:
        raise ParameterError(f"{name}: expected shape (3,) (the diagonal), got {len(items)} values")
    a, b, c = (_num(f"{name}[{i}]", x, lo, hi) for i, x in enumerate(items))
    return (a, b, c)


@dataclass(frozen=True)
class ControllerParams:
    """Parameters of :func:`rehablfd.control.step.step`.

    Parameters
    ----------
    mode : ModeParams
        ε, ε_min, γ of eq. 4 (see :mod:`rehablfd.control.modes`).
    tau : float
        τ > 0, temporal scaling [s]: the demonstration's duration (the DMP's τ). With the path's
        ``α_s = -ln s_end``, ``κ = 1`` runs the path in exactly ``τ`` (eq. 4 with ``α_s``
        explicit, see :func:`rehablfd.control.law.phase_rate`).
    a_stiff : float or (3,)
        Diagonal of A_stiff [m/(N s)], eq. 5; default the paper's 0.001 I. At most 0.05.
    deadband : float
        Tangential deadband [N] (paper: 2 N, §IV-C-1).
    k_restore : float
        Restoring stiffness towards the reference pose at ``s`` [1/s] (``v += k (p(s) - p)``);
        0 reproduces the paper, > 0 is its future work (bounded deviation ``A f_o / k``).
        At most 50 (``k dt < 0.1`` at 500 Hz).
    k_orient : float
        Orientation tracking gain [1/s] (``ω += k rotvec(q(s) ⊗ q*)``). At most 50.
    v_max : float
        Linear speed cap [m/s]; also caps the pace so that the path speed stays below it.
        Default 0.25 m/s (ISO/TS 15066's usual collaborative speed). In (0, 1].
    w_max : float
        Angular speed cap [rad/s], in (0, π].
    a_max : float
        Linear acceleration limit of the command [m/s²], in (0, 2] (the UR5e's 2 m/s²).
    alpha_max : float
        Angular acceleration limit of the command [rad/s²], in (0, 20].
    path_accel_share : float
        Share of ``a_max`` the phase planner may use for the tangential acceleration (start,
        reversal, resume); the wall + restoring term gets what the path leaves of ``a_max``
        each step (all of it at a steady pace). In (0, 1); default 0.75 (1.5 m/s²: a reversal
        from 0.25 m/s turns in 0.17 s over 21 mm).
    halt_force : float
        ``‖f_ex‖ >=`` this halts in the same step [N]; in (0, 50] (paper: 50 N).
    halt_deceleration : float
        Deceleration the robot is asked to stop with on a halt [m/s²] (speedStop), in (0, 20].
    stale_after : float
        A measurement older than this halts [s]; default 10 ms = 5 periods at 500 Hz.
    max_dt : float
        A step period longer than this halts [s] (the loop stalled); default 20 ms.
    tunnel_radius : float
        ``‖p - p(s)‖`` above this halts [m]. Default 7.5 cm: twice the paper's largest observed
        deviation (3.7 cm with deliberate pushing, §IV-B).
    tunnel_angle : float
        Orientation error above this halts [rad] (default 0.6 rad ≈ 34°).
    hysteresis : float
        The force must come back this far inside the corridor to end a reversal [N].
    violation_steps : int
        Consecutive violating samples before a reversal starts (1 = the first; at most 5,
        i.e. 10 ms at 500 Hz).
    min_reversal_s : float
        Shortest reversal [s] before forward motion may resume, in [0, 5]. Without it, at a
        range-of-motion block the force drops back inside as soon as the robot backs off by a
        millimetre and the controller chatters between reversing and resuming (docs/control.md,
        "Supervisor: corridor -> reverse -> resume"); 0.3 s backs off a few centimetres and relieves the patient.
    resume_accel : float
        Path-acceleration cap [m/s²] of the ramp out of a reversal (from RESUME until the forward
        pace is reached), in (0, 2]; the effective cap is ``min(resume_accel,
        path_accel_share a_max)``, so 2 reproduces the unramped law. Default 0.25 m/s²: the
        relaxed limb's inertial reaction ``m a`` (≈ 2 kg effective at the wrist) stays ≈ 0.5 N,
        inside even a σ = 0.5 N corridor, where the 1.5 m/s² turn puts |f| above its steady value
        and re-triggers the reversal every ``min_reversal_s`` after a burst (docs/control.md,
        "Supervisor: corridor -> reverse -> resume", experiment 7); turning from a 0.1 m/s retreat to 0.1 m/s forward then takes 0.8 s. Speeding up only:
        the reversal itself, braking and the corridor check are unchanged.
    corridor_sides : {"upper", "both"}
        Which side of the corridor triggers a reversal. The paper reverses on excess force;
        ``"both"`` also reverses when the force drops below the corridor's lower limit.
    reverse_kappa : float
        Pace of a reversal as a fraction of the demonstration's, in (0, 1].
    reverse_speed : float
        Path-speed cap of a reversal [m/s] (default the paper's passive 0.1 m/s), ``<= v_max``.
    kappa_max : float
        Cap on κ = max(ε_min, ε + γ f_t): 1 = never faster than the demonstration. In (0, 1].
    max_reversals : int
        Reversals allowed at one place of the path (starting within 5 % of progress of each
        other, ``supervisor.BLOCK_PROGRESS_TOL``): when the last of them has ended (the force back
        inside, the robot backed off) the supervisor halts instead of resuming, with the reason
        "path blocked". A range-of-motion block otherwise reverses, resumes and meets the block
        again until the time limit. In [1, 100]; default 5.
    stall_after_s : float
        A force-paced mode (γ > 0) whose pace stays below
        :data:`~rehablfd.control.supervisor.STALL_KAPPA` of the demonstration's, or a reversal
        held at the start with the force still outside, for this long halts with the reason
        "stalled" [s] (the patient's effort no longer carries the exercise). In (0, 600]; default 10.
    start_tol_m : float
        Position error [m] at which the approach to the start pose is over
        (:mod:`rehablfd.control.approach`). In (0, 0.01]; default :data:`DEFAULT_START_TOL_M`.
        The rest check between repetitions approaches with a tighter one (docs/robot.md, "The
        rest check between repetitions"): the relaxed arm's force depends on the pose.
    """

    mode: ModeParams
    tau: float
    a_stiff: Vec3 = (0.001, 0.001, 0.001)
    deadband: float = 2.0
    k_restore: float = 0.0
    k_orient: float = 2.0
    v_max: float = 0.25
    w_max: float = 1.0
    a_max: float = 2.0
    alpha_max: float = 4.0
    path_accel_share: float = 0.75
    halt_force: float = 50.0
    halt_deceleration: float = 10.0
    stale_after: float = 0.010
    max_dt: float = 0.020
    tunnel_radius: float = 0.075
    tunnel_angle: float = 0.6
    hysteresis: float = 2.0
    violation_steps: int = 1
    min_reversal_s: float = 0.3
    resume_accel: float = 0.25
    corridor_sides: Literal["upper", "both"] = "upper"
    reverse_kappa: float = 0.5
    reverse_speed: float = 0.1
    kappa_max: float = 1.0
    max_reversals: int = 5
    stall_after_s: float = 10.0
    start_tol_m: float = DEFAULT_START_TOL_M

    def __post_init__(self) -> None:
        if not isinstance(self.mode, ModeParams):
            raise ParameterError(f"mode: expected ModeParams, got {type(self.mode).__name__}")
        fix = object.__setattr__
        fix(self, "tau", _num("tau", self.tau, 0.0, 1e4, lo_open=True))
        fix(self, "a_stiff", _vec3("a_stiff", self.a_stiff, 0.0, 0.05))
        fix(self, "deadband", _num("deadband", self.deadband, 0.0, 20.0))
        fix(self, "k_restore", _num("k_restore", self.k_restore, 0.0, 50.0))
        fix(self, "k_orient", _num("k_orient", self.k_orient, 0.0, 50.0))
        fix(self, "v_max", _num("v_max", self.v_max, 0.0, 1.0, lo_open=True))
        fix(self, "w_max", _num("w_max", self.w_max, 0.0, math.pi, lo_open=True))
        fix(self, "a_max", _num("a_max", self.a_max, 0.0, A_MAX_CEILING, lo_open=True))
        fix(self, "alpha_max", _num("alpha_max", self.alpha_max, 0.0, 20.0, lo_open=True))
        share = _num("path_accel_share", self.path_accel_share, 0.0, 1.0, lo_open=True)
        if share >= 1.0:
            raise ParameterError(
                f"path_accel_share: must be < 1 (the wall needs some), got {share:g}"
            )
        fix(self, "path_accel_share", share)
        fix(
            self,
            "halt_force",
            _num("halt_force", self.halt_force, 0.0, HALT_FORCE_CEILING_N, lo_open=True),
        )
        fix(
            self,
            "halt_deceleration",
            _num("halt_deceleration", self.halt_deceleration, 0.0, 20.0, lo_open=True),
        )
        fix(self, "stale_after", _num("stale_after", self.stale_after, 0.0, 0.1, lo_open=True))
        fix(self, "max_dt", _num("max_dt", self.max_dt, 0.0, 0.1, lo_open=True))
        fix(
            self, "tunnel_radius", _num("tunnel_radius", self.tunnel_radius, 0.0, 0.5, lo_open=True)
        )
        fix(
            self,
            "tunnel_angle",
            _num("tunnel_angle", self.tunnel_angle, 0.0, math.pi, lo_open=True),
        )
        fix(self, "hysteresis", _num("hysteresis", self.hysteresis, 0.0, 50.0))
        steps = self.violation_steps
        if isinstance(steps, bool) or not isinstance(steps, int) or not 1 <= steps <= 5:
            raise ParameterError(f"violation_steps: expected an integer in [1, 5], got {steps!r}")
        fix(self, "min_reversal_s", _num("min_reversal_s", self.min_reversal_s, 0.0, 5.0))
        fix(
            self,
            "resume_accel",
            _num("resume_accel", self.resume_accel, 0.0, A_MAX_CEILING, lo_open=True),
        )
        if self.corridor_sides not in ("upper", "both"):
            raise ParameterError(
                f"corridor_sides: expected 'upper' or 'both', got {self.corridor_sides!r}"
            )
        fix(
            self, "reverse_kappa", _num("reverse_kappa", self.reverse_kappa, 0.0, 1.0, lo_open=True)
        )
        fix(
            self,
            "reverse_speed",
            _num("reverse_speed", self.reverse_speed, 0.0, self.v_max, lo_open=True),
        )
        fix(self, "kappa_max", _num("kappa_max", self.kappa_max, 0.0, 1.0, lo_open=True))
        n = self.max_reversals
        if isinstance(n, bool) or not isinstance(n, int) or not 1 <= n <= MAX_REVERSALS_CEILING:
            raise ParameterError(
                f"max_reversals: expected an integer in [1, {MAX_REVERSALS_CEILING}], got {n!r}"
            )
        fix(
            self,
            "stall_after_s",
            _num("stall_after_s", self.stall_after_s, 0.0, 600.0, lo_open=True),
        )
        fix(self, "start_tol_m", _num("start_tol_m", self.start_tol_m, 0.0, 0.01, lo_open=True))
        if self.mode.eps > self.kappa_max:
            raise ParameterError(
                f"mode.eps: baseline {self.mode.eps:g} is above kappa_max {self.kappa_max:g}"
            )

    def warnings(self, f_t_max: float = F_T_MAX_DEFAULT) -> tuple[str, ...]:
        """Human-readable warnings about parameters that are valid but worth a second look.

        - the mode would exceed the demonstration's pace at ``f_t,max`` (the cap will act);
        - the admittance envelope ``a_max / (2π A)`` is below 40 N at 4 Hz (160 N·Hz: the
          paper's largest intentional force at the upper frequency of voluntary motion, §IV-D;
          see :mod:`rehablfd.control.passivity`).
        """
        out: list[str] = []
        pace = pace_warning(self.mode, f_t_max, self.kappa_max)
        if pace:
            out.append(pace)
        a = max(self.a_stiff)
        if a > 0.0:
            envelope = self.a_max / (2.0 * math.pi * a)
            if envelope < VOLUNTARY_ENVELOPE_NHZ:
                out.append(
                    f"a_stiff: acceleration envelope F_max*f <= {envelope:.0f} N*Hz is below "
                    f"{VOLUNTARY_ENVELOPE_NHZ:.0f} N*Hz (40 N at 4 Hz, voluntary motion): "
                    "orthogonal forces will saturate the acceleration limit"
                )
        return tuple(out)
