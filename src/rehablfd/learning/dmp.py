"""Cartesian DMP with an explicit phase, learned normalised by the demonstrator's limb length.

A demonstration ``(t, p, q)`` in the body frame is learned as a position DMP (Ijspeert et al.
2013) and an orientation DMP on unit quaternions (Ude et al. 2014) sharing one canonical phase
``s(t) = exp(−α_s t / τ)``; equations and notation in :mod:`rehablfd.learning.dmp_core`.

Positions are divided by the demonstrator's limb length ``L_demo`` before learning, so the DMP
lives in limb lengths. Executing it for a patient of limb length ``L`` multiplies by ``L``: the
path length ``D`` scales with ``L`` and the reach ratio ``R = D / L`` is the same for every
patient (exactly, since the position system is linear). Orientation is not scaled.

The phase is an **input**: :meth:`CartesianDMP.reference_path` integrates the DMP once, at the
demonstration's timing, and tabulates the poses over ``s`` in a
:class:`~rehablfd.learning.reference.ReferencePath`. The controller then moves ``s`` at any pace
or backwards; the path it traces cannot depend on that pace.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rehablfd.errors import ParameterError
from rehablfd.geometry import quaternion as quat
from rehablfd.learning import dmp_core
from rehablfd.learning.reference import ReferencePath
from rehablfd.learning.trajectory import Trajectory

Array = NDArray[np.float64]

MIN_STEPS_PER_TAU = 2000
"""The RK4 integrator takes about this many steps per demonstration duration (and >= 20 per
basis function); at α_z = 25 that is ω_n h <= 0.007, far inside RK4's accuracy."""

MAX_ROLLOUT_SAMPLES = 1_000_000
"""At most this many poses in a rollout (and in ``n_demo_samples``): 9 hours at 30 fps, 1000 s at
1 kHz; more is a corrupt file or a mistyped ``dt``, not a demonstration (and would exhaust memory)."""


@dataclass(frozen=True)
class DmpParams:
    """Gains and basis of the Cartesian DMP (defaults: movement_primitives' ``CartesianDMP``).

    Parameters
    ----------
    n_basis : number of Gaussian basis functions per degree of freedom (2..1000).
    alpha_z : spring-damper gain α_z of the transformation systems [–].
    beta_z : spring gain β_z [–]; ``alpha_z / 4`` makes the system critically damped.
    alpha_s : canonical decay α_s [–]; the phase reaches ``s_end = exp(−alpha_s)`` at ``t = τ``
        (default ``ln 100``: ``s_end = 0.01``).
    basis_overlap : value of each basis function at its neighbour's centre, in (0, 1).
    regularisation : ridge coefficient λ of the weight fit [–], >= 0.
    """

    n_basis: int = 50
    alpha_z: float = 25.0
    beta_z: float = 6.25
    alpha_s: float = math.log(100.0)
    basis_overlap: float = 0.8
    regularisation: float = 1e-6

    def __post_init__(self) -> None:
        if isinstance(self.n_basis, bool) or not isinstance(self.n_basis, (int, np.integer)):
            raise ParameterError(f"DMP n_basis: expected an integer, got {self.n_basis!r}")
        if not 2 <= int(self.n_basis) <= 1000:
            raise ParameterError(f"DMP n_basis: must be in [2, 1000], got {self.n_basis}")
        for name in ("alpha_z", "beta_z", "alpha_s"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0.0):
                raise ParameterError(f"DMP {name}: must be a finite number > 0, got {value!r}")
        if not (isinstance(self.basis_overlap, (int, float)) and 0.0 < self.basis_overlap < 1.0):
            raise ParameterError(
                f"DMP basis_overlap: must be in (0, 1), got {self.basis_overlap!r}"
            )
        reg = self.regularisation
        if not (isinstance(reg, (int, float)) and math.isfinite(reg) and reg >= 0.0):
            raise ParameterError(f"DMP regularisation: must be a finite number >= 0, got {reg!r}")


def _check_limb_length(value: float, name: str = "limb_length") -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ParameterError(f"{name}: expected a number of metres, got {value!r}") from None
    if not (math.isfinite(v) and 0.1 <= v <= 2.0):
        raise ParameterError(f"{name}: must be between 0.1 m and 2 m, got {value!r}")
    return v


def _array(value: ArrayLike, shape: tuple[int, ...], name: str) -> Array:
    arr = np.array(value, dtype=float)
    if arr.shape != shape:
        raise ParameterError(f"{name}: expected shape {shape}, got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ParameterError(f"{name}: contains NaN or inf")
    arr.setflags(write=False)
    return arr


def _same_hemisphere(q: Array, ref: Array) -> Array:
    """``q`` or ``-q``, whichever is closer to ``ref``: a moved start or goal keeps the learned
    branch of the orientation error (the DMP's ``2 log`` is taken on S³, dmp_core)."""
    return -q if float(np.dot(q, ref)) < 0.0 else q


@dataclass(frozen=True, eq=False)  # holds arrays: identity equality
class CartesianDMP:
    """A learned Cartesian DMP; positions in units of the demonstrator's limb length.

    Build it with :meth:`fit` (or from an exercise file). Attributes are read-only arrays.

    Parameters
    ----------
    params : gains and basis.
    tau : τ, the demonstration's duration [s].
    weights_position, weights_orientation : ``(n_basis, 3)`` forcing-term weights.
    start_position, goal_position : ``(3,)`` normalised start and goal [limb lengths].
    start_quaternion, goal_quaternion : ``(4,)`` w-x-y-z.
    limb_length : the demonstrator's limb length ``L_demo`` [m].
    n_demo_samples : poses in the demonstration (sets :meth:`rollout`'s default step).
    start_velocity : ``(3,)`` initial ``ẏ`` [limb lengths / s] (default: at rest).
    start_angular_velocity : ``(3,)`` initial ``ω`` [rad/s], body frame (default: at rest).

    The initial rates are the demonstration's (the finite-difference values the forcing targets
    assume). A filtered video demonstration rarely starts exactly at rest; starting the rollout at
    rest regardless leaves a transient (docs/learning.md, "Initial rates").
    """

    params: DmpParams
    tau: float
    weights_position: Array
    weights_orientation: Array
    start_position: Array
    goal_position: Array
    start_quaternion: Array
    goal_quaternion: Array
    limb_length: float
    n_demo_samples: int = 1000
    start_velocity: Array = field(default_factory=lambda: np.zeros(3))
    start_angular_velocity: Array = field(default_factory=lambda: np.zeros(3))
    _basis: tuple[Array, Array] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if not isinstance(self.params, DmpParams):
            raise ParameterError(
                f"DMP params: expected DmpParams, got {type(self.params).__name__}"
            )
        tau = float(self.tau)
        if not (math.isfinite(tau) and tau > 0.0):
            raise ParameterError(f"DMP tau: must be a duration > 0 s, got {self.tau!r}")
        n = int(self.params.n_basis)
        setter = object.__setattr__
        setter(self, "tau", tau)
        setter(self, "limb_length", _check_limb_length(self.limb_length, "DMP limb_length"))
        for name, shape in (
            ("weights_position", (n, 3)),
            ("weights_orientation", (n, 3)),
            ("start_position", (3,)),
            ("goal_position", (3,)),
        ):
            setter(self, name, _array(getattr(self, name), shape, f"DMP {name}"))
        for name in ("start_velocity", "start_angular_velocity"):
            setter(self, name, _array(getattr(self, name), (3,), f"DMP {name}"))
        for name in ("start_quaternion", "goal_quaternion"):
            q = quat.check_quaternion(
                _array(getattr(self, name), (4,), f"DMP {name}"), f"DMP {name}"
            )
            q.setflags(write=False)
            setter(self, name, q)
        if not 2 <= int(self.n_demo_samples) <= MAX_ROLLOUT_SAMPLES:
            raise ParameterError(
                f"DMP n_demo_samples: must be in [2, {MAX_ROLLOUT_SAMPLES}], "
                f"got {self.n_demo_samples}"
            )
        setter(self, "n_demo_samples", int(self.n_demo_samples))
        p = self.params
        setter(self, "_basis", dmp_core.basis(n, p.alpha_s, p.basis_overlap))

    # ------------------------------------------------------------------ learning
    @classmethod
    def fit(
        cls, traj: Trajectory, limb_length: float, params: DmpParams | None = None
    ) -> CartesianDMP:
        """Learn a DMP from a demonstration by regularised least squares.

        Positions are normalised by ``limb_length`` (the demonstrator's, [m]); forcing targets
        invert the transformation systems (Ijspeert et al. 2013 eq. 2.1; Ude et al. 2014 eq. 16)
        with finite-difference derivatives; weights solve ``(XᵀX + λI) W = XᵀF`` with ``X`` the
        normalised basis times the phase (:func:`dmp_core.design_matrix`).

        Raises
        ------
        ParameterError
            ``traj`` is not a :class:`Trajectory`, ``limb_length`` is outside [0.1, 2] m, or
            the parameters are invalid.
        """
        if not isinstance(traj, Trajectory):
            raise ParameterError(f"DMP fit: expected a Trajectory, got {type(traj).__name__}")
        params = DmpParams() if params is None else params
        if not isinstance(params, DmpParams):
            raise ParameterError(f"DMP fit: params must be DmpParams, got {type(params).__name__}")
        length = _check_limb_length(limb_length)
        t = traj.times - traj.times[0]
        tau = float(t[-1])
        y = traj.positions / length
        q = traj.quaternions
        centers, widths = dmp_core.basis(params.n_basis, params.alpha_s, params.basis_overlap)
        x = dmp_core.design_matrix(np.exp(-params.alpha_s * t / tau), centers, widths)
        targets = np.hstack(
            (
                dmp_core.position_targets(t, y, tau, params.alpha_z, params.beta_z),
                dmp_core.orientation_targets(t, q, tau, params.alpha_z, params.beta_z),
            )
        )
        w = dmp_core.ridge_fit(x, targets, params.regularisation)
        v0 = np.gradient(y[:2], t[:2], axis=0)[0]  # = position_targets' first velocity
        w0 = dmp_core.angular_velocities(t[:3], q[:3])[0]
        return cls(
            params,
            tau,
            w[:, :3],
            w[:, 3:],
            y[0],
            y[-1],
            q[0],
            q[-1],
            length,
            traj.n_samples,
            v0,
            w0,
        )

    # ------------------------------------------------------------------ phase
    @property
    def s_end(self) -> float:
        """Phase at the end of the demonstration, ``exp(−alpha_s)``."""
        return math.exp(-self.params.alpha_s)

    def phase(self, times: ArrayLike) -> Array:
        """Canonical phase at nominal timing, ``s(t) = exp(−α_s t / τ)`` (Ijspeert 2013 eq. 2.2)."""
        return np.exp(-self.params.alpha_s * np.asarray(times, dtype=float) / self.tau)

    def forcing(self, phases: ArrayLike) -> Array:
        """Forcing terms ``(f_p, f_o)`` at the phases, shape ``(n, 6)``."""
        s = np.atleast_1d(np.asarray(phases, dtype=float))
        x = dmp_core.design_matrix(s, *self._basis)
        return x @ np.hstack((self.weights_position, self.weights_orientation))

    # ------------------------------------------------------------------ execution
    def _integrate(
        self, times: Array, start: Array, goal: Array, h_max: float | None = None
    ) -> Array:
        """States ``(y, v, q, w)`` (normalised) at ``times`` [s] from 0, RK4 on a fine grid
        (steps of at most ``h_max`` [s], default :data:`MIN_STEPS_PER_TAU` per τ)."""
        if h_max is None:
            h_max = self.tau / max(MIN_STEPS_PER_TAU, 20 * self.params.n_basis)
        grid, idx = dmp_core.fine_grid(times, h_max)
        stage_t = np.empty(2 * grid.shape[0] - 1)
        stage_t[0::2] = grid
        stage_t[1::2] = 0.5 * (grid[:-1] + grid[1:])
        forcing = self.forcing(self.phase(stage_t))
        gains = (self.params.alpha_z, self.params.beta_z, self.tau)
        rates = np.concatenate((self.start_velocity, self.start_angular_velocity))
        return dmp_core.integrate(grid, forcing, start, goal, gains, rates)[idx]

    def _endpoints(
        self,
        limb_length: float,
        start: ArrayLike | None,
        goal: ArrayLike | None,
        start_quaternion: ArrayLike | None,
        goal_quaternion: ArrayLike | None,
    ) -> tuple[Array, Array]:
        y0 = self.start_position if start is None else _array(start, (3,), "start") / limb_length
        g = self.goal_position if goal is None else _array(goal, (3,), "goal") / limb_length
        q0 = (
            self.start_quaternion
            if start_quaternion is None
            else _same_hemisphere(
                quat.check_quaternion(
                    _array(start_quaternion, (4,), "start_quaternion"), "start_quaternion"
                ),
                self.start_quaternion,
            )
        )
        qg = (
            self.goal_quaternion
            if goal_quaternion is None
            else _same_hemisphere(
                quat.check_quaternion(
                    _array(goal_quaternion, (4,), "goal_quaternion"), "goal_quaternion"
                ),
                self.goal_quaternion,
            )
        )
        return np.concatenate((y0, q0)), np.concatenate((g, qg))

    def reference_path(
        self,
        limb_length: float,
        start: ArrayLike | None = None,
        goal: ArrayLike | None = None,
        n_knots: int = 2000,
        *,
        start_quaternion: ArrayLike | None = None,
        goal_quaternion: ArrayLike | None = None,
    ) -> ReferencePath:
        """The path over the phase for a patient of ``limb_length`` [m], body frame.

        The DMP is integrated once at nominal timing (``t`` in ``[0, τ]``, knots equally spaced
        in time, so ``s`` from 1 to ``s_end``) and tabulated; positions are scaled by
        ``limb_length``. ``start`` / ``goal`` [m] (body frame, patient scale) replace the learned
        start and goal positions; ``start_quaternion`` / ``goal_quaternion`` the orientations.

        Raises
        ------
        ParameterError
            Invalid limb length, endpoint shapes, non-finite values, ``n_knots`` < 4.
        """
        length = _check_limb_length(limb_length)
        if isinstance(n_knots, bool) or not isinstance(n_knots, (int, np.integer)) or n_knots < 4:
            raise ParameterError(
                f"reference_path n_knots: must be an integer >= 4, got {n_knots!r}"
            )
        start7, goal7 = self._endpoints(length, start, goal, start_quaternion, goal_quaternion)
        times = np.linspace(0.0, self.tau, n_knots)
        states = self._integrate(times, start7, goal7)
        return ReferencePath(self.phase(times), states[:, :3] * length, states[:, 6:10])

    def coarse_states(self, n_steps: int) -> Array:
        """States ``(y, v, q, w)`` (n_steps + 1, 13) at the demonstration's timing on an RK4 grid of
        ``n_steps`` equal steps, normalised units (limb lengths, rad/s): for checking a DMP's
        path (:mod:`rehablfd.learning.plausibility`), not for executing it."""
        times = np.linspace(0.0, self.tau, int(n_steps) + 1)
        start7, goal7 = self._endpoints(self.limb_length, None, None, None, None)
        return self._integrate(times, start7, goal7, h_max=self.tau / int(n_steps))

    def rollout(self, limb_length: float, dt: float | None = None) -> Trajectory:
        """The trajectory at the demonstration's timing, scaled to ``limb_length`` [m].

        Times from 0 to τ in steps of ``dt`` [s] (default: the demonstration's mean step,
        ``τ / (n_demo_samples − 1)``); the last sample is at τ.
        """
        length = _check_limb_length(limb_length)
        if dt is None:
            n = self.n_demo_samples
        else:
            if not (isinstance(dt, (int, float)) and math.isfinite(dt) and 0.0 < dt <= self.tau):
                raise ParameterError(f"rollout dt: must be in (0, tau={self.tau:g}] s, got {dt!r}")
            n = math.ceil(self.tau / dt - 1e-9) + 1
            if n > MAX_ROLLOUT_SAMPLES:
                raise ParameterError(
                    f"rollout dt: {dt!r} s gives {n} poses over tau={self.tau:g} s, more "
                    f"than {MAX_ROLLOUT_SAMPLES}; use a step >= {self.tau / (MAX_ROLLOUT_SAMPLES - 1):.3g} s"
                )
        times = np.minimum(np.arange(n) * (self.tau / (n - 1) if dt is None else dt), self.tau)
        times[-1] = self.tau
        start7, goal7 = self._endpoints(length, None, None, None, None)
        states = self._integrate(times, start7, goal7)
        return Trajectory(times, states[:, :3] * length, states[:, 6:10])
