"""Where to put the UR5e for an exercise: its IK along the whole path, scored per base pose.

Pure numpy over UR's DH kinematics (:mod:`rehablfd.sim.ur5e_dh`), no MuJoCo stepping: for a
candidate base pose (position and yaw in the world), every sampled TCP pose of the path (body
frame, placed through the patient's ``T_world_body``) is solved by damped least squares on the
6-D pose error, warm-started from the previous sample (the robot follows the path continuously;
the first sample tries :data:`IK_SEEDS`, the seeds the simulator poses the robot with). A pose
is kept when the IK residual is under :data:`RESIDUAL_TOL_M` / :data:`RESIDUAL_TOL_RAD`; its
margin is the smallest, over the path, of

* the reach margin: how far the wrist-1 point lies inside the sphere the straight arm reaches
  (``|a2| + |a3|`` from the shoulder-lift axis) [m];
* the elbow's distance to folding on itself (``π − |q3|``) and the wrist's to its singularity
  (``|q5|`` near 0 or π), as the arc they leave on a :data:`LINK_LEVER_M` lever [m];
* with the trunk given, the upper arm's and forearm's clearance from it (capsules of
  :data:`LINK_RADIUS_M` about the segments between the DH origins 1…4, the trunk a capsule) [m];
  the wrist links hold the patient's wrist and come as close to the body as the hand does.

A path that is not reached scores minus its worst residual [m]. :func:`choose_base` searches a
grid of base positions around the seat (the base facing the seat, as the fixed placement does),
drops those closer than :data:`MIN_TRUNK_CLEARANCE_M` to the trunk's vertical axis, and returns
the best; it refuses when no candidate reaches the path with :data:`MIN_MARGIN_M` to spare.

Not checked here: collisions of the robot's links with the patient's arm and head (the
simulation has no contacts either: docs/simulation.md, "Known limits").
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rehablfd.errors import ParameterError
from rehablfd.sim import ur5e_dh

Array = NDArray[np.float64]

#: IK seeds of the first path sample (those of rehablfd.sim.posing.ROBOT_IK_SEEDS: elbow up,
#: wrist down, the arm along the base's −x)
IK_SEEDS: tuple[tuple[float, ...], ...] = (
    (0.0, -1.9, 1.9, -1.57, -1.57, 0.0),
    (0.0, -1.2, 1.5, -1.9, -1.57, 0.0),
    (0.5, -1.5, 1.8, -1.8, -1.57, 0.0),
    (-0.5, -1.5, 1.8, -1.8, -1.57, 0.0),
)
RESIDUAL_TOL_M = 1e-3  #: IK position residual accepted along the path [m]
RESIDUAL_TOL_RAD = math.radians(0.5)  #: IK rotation residual accepted [rad]
LINK_RADIUS_M = 0.06  #: the UR5e's links as capsules of this radius, for the trunk clearance [m]
LINK_LEVER_M = 0.1  #: lever turning the elbow's and wrist's angular margins into metres [m]
MIN_MARGIN_M = 0.02  #: the margin a chosen placement must keep everywhere on the path [m]
#: the base's least horizontal distance from the trunk's axis [m]: the trunk's 0.13 m radius, the
#: base's 0.075 m, and room for the shoulder link and the therapist's hand
MIN_TRUNK_CLEARANCE_M = 0.40
#: the straight arm's reach from the shoulder-lift axis to the wrist-1 point [m]
ARM_REACH_M = abs(ur5e_dh.DH_A[1]) + abs(ur5e_dh.DH_A[2])
#: the candidate grid, relative to the seat (trunk_position) in the world [m]: lateral (towards the
#: exercising side), forward, up
GRID_LATERAL_M: tuple[float, ...] = (-0.2, 0.0, 0.2, 0.35, 0.5, 0.65, 0.8)
GRID_FORWARD_M: tuple[float, ...] = (0.3, 0.45, 0.6, 0.75, 0.9)
GRID_UP_M: tuple[float, ...] = (0.0, 0.15, 0.3, 0.45)
#: path samples solved per candidate; the coarse pass that orders the candidates solves fewer
N_SAMPLES = 50
N_COARSE = 10
#: a coarse pass stops a candidate this far out of reach [m] (it ranks last anyway)
COARSE_GIVE_UP_M = 0.05


def _frames(q: Array) -> list[Array]:
    """``T_base_i`` for i = 0..6 (DH frames, the flange last)."""
    t = np.eye(4)
    out = [t]
    for i in range(6):
        t = t @ ur5e_dh.dh_transform(q[i], ur5e_dh.DH_D[i], ur5e_dh.DH_A[i], ur5e_dh.DH_ALPHA[i])
        out.append(t)
    return out


def _rot_log(r: Array) -> Array:
    """The rotation vector of ``r`` [rad]."""
    c = min(1.0, max(-1.0, 0.5 * (float(np.trace(r)) - 1.0)))
    ang = math.acos(c)
    v = np.array([r[2, 1] - r[1, 2], r[0, 2] - r[2, 0], r[1, 0] - r[0, 1]])
    if ang < 1e-9:
        return 0.5 * v
    if math.pi - ang < 1e-6:  # near π: the axis from the symmetric part
        axis = np.sqrt(np.maximum(0.0, (np.diag(r) + 1.0) / 2.0))
        k = int(np.argmax(axis))
        axis = axis * np.sign(np.where(np.arange(3) == k, 1.0, r[k] + r[:, k]))
        return ang * axis / np.linalg.norm(axis)
    return ang * v / (2.0 * math.sin(ang))


def _solve(
    target: Array, t_flange_tcp: Array, q0: Array, iterations: int = 60, damping: float = 1e-3
) -> tuple[Array, float, float, list[Array]]:
    """DLS IK of the TCP to ``target`` (``T_base_tcp``) from ``q0``: (q, position residual [m],
    rotation residual [rad], the DH frames at q)."""
    q = q0.copy()
    lo = np.array([lim[0] for lim in ur5e_dh.JOINT_LIMITS])
    hi = np.array([lim[1] for lim in ur5e_dh.JOINT_LIMITS])
    ep = er = prev = math.inf
    fr = _frames(q)
    for _ in range(iterations):
        fr = _frames(q)
        tcp = fr[6] @ t_flange_tcp
        err = np.concatenate((target[:3, 3] - tcp[:3, 3], _rot_log(target[:3, :3] @ tcp[:3, :3].T)))
        ep, er = float(np.linalg.norm(err[:3])), float(np.linalg.norm(err[3:]))
        total = ep + LINK_LEVER_M * er
        if (ep < 1e-6 and er < 1e-5) or (ep > RESIDUAL_TOL_M and total > prev - 1e-7):
            break  # converged, or the pose error stalled short of the target (out of reach)
        prev = total
        jac = np.empty((6, 6))
        for i in range(6):
            z, o = fr[i][:3, 2], fr[i][:3, 3]
            jac[:3, i] = np.cross(z, tcp[:3, 3] - o)
            jac[3:, i] = z
        dq = jac.T @ np.linalg.solve(jac @ jac.T + damping**2 * np.eye(6), err)
        step = float(np.max(np.abs(dq)))
        if step > 0.3:
            dq *= 0.3 / step
        q = np.clip(q + dq, lo, hi)
    return q, ep, er, fr


def _margin(
    q: Array, fr: list[Array], trunk: tuple[Array, Array, float] | None = None
) -> tuple[float, str]:
    """The pose's margin [m]: reach, elbow fold, wrist singularity and, with ``trunk`` (its axis's
    ends and radius, base frame), the links' clearance from the trunk (module docstring); and the
    name of the smallest."""
    reach = ARM_REACH_M - float(np.linalg.norm(fr[3][:3, 3] - fr[1][:3, 3]))
    elbow = LINK_LEVER_M * (math.pi - abs(float(q[2])))
    wrist = LINK_LEVER_M * abs(math.asin(max(-1.0, min(1.0, math.sin(float(q[4]))))))
    named = [
        (reach, "the arm's reach"),
        (elbow, "the elbow folded"),
        (wrist, "the wrist singularity"),
    ]
    if trunk is not None:
        named.append((_link_clearance(fr, *trunk), "the robot's arm against the trunk"))
    return min(named)


def _link_clearance(fr: list[Array], a: Array, b: Array, radius: float) -> float:
    """Smallest distance [m] of the robot's upper arm and forearm (the segments between the DH
    origins 1…4, each sampled every ≤ 5 cm, as capsules of :data:`LINK_RADIUS_M`) from a capsule
    of axis a–b and ``radius``. The wrist links are left out: they hold the patient's wrist, so
    they are as close to the body as the exercise brings the hand."""
    origins = np.array([f[:3, 3] for f in fr[1:5]])
    t = np.linspace(0.0, 1.0, 10)[:, None]
    pts = np.concatenate([o0 + t * (o1 - o0) for o0, o1 in itertools.pairwise(origins)])
    ab = b - a
    u = np.clip((pts - a) @ ab / float(ab @ ab), 0.0, 1.0)
    d = np.linalg.norm(pts - (a + u[:, None] * ab), axis=1)
    return float(np.min(d)) - radius - LINK_RADIUS_M


def base_transform(position: ArrayLike, yaw_rad: float) -> Array:
    """``T_world_base`` of a base at ``position`` [m] turned ``yaw_rad`` about the vertical."""
    t = np.eye(4)
    c, s = math.cos(yaw_rad), math.sin(yaw_rad)
    t[:3, :3] = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    t[:3, 3] = np.asarray(position, dtype=float)
    return t


def tcp_offset(handle_length: float, tcp_rotvec: ArrayLike) -> Array:
    """``T_flange_tcp`` of the simulated handle (:class:`rehablfd.sim.scene.SimConfig`)."""
    rv = np.asarray(tcp_rotvec, dtype=float)
    ang = float(np.linalg.norm(rv))
    k = np.zeros((3, 3))
    if ang > 0:
        a = rv / ang
        k = np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])
    t = np.eye(4)
    t[:3, :3] = np.eye(3) + math.sin(ang) * k + (1 - math.cos(ang)) * k @ k
    t[:3, 3] = [0.0, 0.0, handle_length]
    return t


@dataclass(frozen=True)
class PathReach:
    """The robot's IK along a path from one base pose."""

    margin_m: (
        float  # the smallest margin over the path [m]; minus the worst residual when not reached
    )
    reached: bool  # every sample solved within the residual tolerances
    worst_residual_m: float  # [m]
    worst_phase: float  # share of the path (0..1) at the smallest margin or worst residual
    limit: str  # what sets the margin there ("the arm's reach", ..., "out of reach")
    q: Array  # (n, 6) joint angles along the path [rad]


def path_reach(
    T_world_base: Array,
    T_world_body: Array,
    positions: ArrayLike,
    quaternions: ArrayLike,
    t_flange_tcp: Array,
    stop_below: float = -math.inf,
    trunk: tuple[ArrayLike, ArrayLike, float] | None = None,
) -> PathReach:
    """Solve the UR5e's IK along the path (``positions`` (n, 3) [m], w-x-y-z ``quaternions`` (n, 4),
    body frame) from the base at ``T_world_base``. With ``stop_below`` [m], stop at the first
    sample whose margin is under it (a search's bound: the result's margin is then that sample's,
    an upper bound of the path's, and ``q`` holds the samples solved). With ``trunk`` (the ends of
    the trunk's axis in the world [m] and its radius [m]) the links' clearance from it counts in
    the margin."""
    from rehablfd.geometry import frames

    p = np.asarray(positions, dtype=float)
    qs = np.asarray(quaternions, dtype=float)
    T_base_body = frames.invert(np.asarray(T_world_base, dtype=float)) @ np.asarray(
        T_world_body, dtype=float
    )
    targets = [T_base_body @ frames.from_pose(p[i], qs[i]) for i in range(len(p))]
    T_base_world = frames.invert(np.asarray(T_world_base, dtype=float))
    obstacle = (
        None
        if trunk is None
        else (
            frames.apply(T_base_world, np.asarray(trunk[0], dtype=float)),
            frames.apply(T_base_world, np.asarray(trunk[1], dtype=float)),
            float(trunk[2]),
        )
    )
    best = None
    for seed in IK_SEEDS:
        sol = _solve(targets[0], t_flange_tcp, np.array(seed), iterations=150)
        if best is None or sol[1] + 0.1 * sol[2] < best[1] + 0.1 * best[2]:
            best = sol
        if sol[1] < RESIDUAL_TOL_M and sol[2] < RESIDUAL_TOL_RAD:
            break
    assert best is not None
    q = best[0]
    joints = np.empty((len(p), 6))
    margins = np.empty(len(p))
    residual = np.empty(len(p))
    solved = np.empty(len(p), dtype=bool)
    limits: list[str] = []
    for i, target in enumerate(targets):
        q, ep, er, fr = best if i == 0 else _solve(target, t_flange_tcp, q)
        joints[i] = q
        residual[i] = ep
        solved[i] = ep < RESIDUAL_TOL_M and er < RESIDUAL_TOL_RAD
        margins[i], name = _margin(q, fr, obstacle) if solved[i] else (-ep, "out of reach")
        limits.append(name)
        if margins[i] < stop_below:
            joints, margins, residual, solved = (
                joints[: i + 1],
                margins[: i + 1],
                residual[: i + 1],
                solved[: i + 1],
            )
            break
    denom = max(len(p) - 1, 1)
    k = int(np.argmin(margins))
    return PathReach(
        float(margins[k]),
        bool(np.all(solved)) and len(solved) == len(p),
        float(np.max(residual)),
        k / denom,
        limits[k],
        joints,
    )


@dataclass(frozen=True)
class Placement:
    """A chosen robot base pose for an exercise."""

    position: tuple[float, float, float]  # base origin in the world [m]
    yaw_deg: float  # base rotation about the vertical [deg]
    offset_from_seat: tuple[float, float, float]  # position − the seat (trunk_position) [m]
    margin_m: float  # the path's smallest margin from this base [m]
    trunk_clearance_m: float  # horizontal distance of the base from the trunk's axis [m]
    candidates: int  # base poses tried


def _sample(positions: Array, quaternions: Array, n: int) -> tuple[Array, Array]:
    idx = np.unique(np.linspace(0, len(positions) - 1, min(n, len(positions))).round().astype(int))
    return positions[idx], quaternions[idx]


def choose_base(
    exercise: str,
    T_world_body: Array,
    seat: ArrayLike,
    side: float,
    positions: ArrayLike,
    quaternions: ArrayLike,
    t_flange_tcp: Array,
    offsets: Sequence[tuple[float, float, float]] | None = None,
    n_samples: int = N_SAMPLES,
    trunk: tuple[ArrayLike, ArrayLike, float] | None = None,
) -> Placement:
    """The base position (facing the seat) with the largest margin along the path.

    ``seat`` is the patient's trunk position in the world [m], ``side`` +1 for a right arm, −1
    for a left one; ``offsets`` the candidates relative to the seat (lateral towards ``side``,
    forward, up) [m], default the grid of :data:`GRID_LATERAL_M` × :data:`GRID_FORWARD_M` ×
    :data:`GRID_UP_M`; ``trunk`` (the ends of the trunk's axis in the world and its radius [m])
    adds the links' clearance from the trunk to the margin.

    Raises:
        ParameterError: no candidate keeps :data:`MIN_TRUNK_CLEARANCE_M` from the trunk and reaches
            the whole path with :data:`MIN_MARGIN_M` to spare (the message names the exercise and
            the best margin found).
    """
    seat_p = np.asarray(seat, dtype=float)
    p, q = _sample(
        np.asarray(positions, dtype=float), np.asarray(quaternions, dtype=float), n_samples
    )
    if offsets is None:
        offsets = [(x, y, z) for x in GRID_LATERAL_M for y in GRID_FORWARD_M for z in GRID_UP_M]
    kept = []
    for dx, dy, dz in offsets:
        clearance = math.hypot(dx, dy)
        if clearance < MIN_TRUNK_CLEARANCE_M:
            continue
        pos = seat_p + np.array([side * dx, dy, dz])
        kept.append(
            (base_transform(pos, math.atan2(pos[1] - seat_p[1], pos[0] - seat_p[0])), clearance)
        )
    tried = len(kept)
    # coarse pass on a few samples, then the full path from the most promising candidate down,
    # each stopped as soon as it cannot beat the best so far (the score is a minimum over the path)
    pc, qc = _sample(p, q, N_COARSE)
    coarse = [
        path_reach(
            T, T_world_body, pc, qc, t_flange_tcp, stop_below=-COARSE_GIVE_UP_M, trunk=trunk
        ).margin_m
        for T, _ in kept
    ]
    best: tuple[float, Array, float, float] | None = None
    why = ""
    for k in np.argsort(coarse)[::-1]:
        T, clearance = kept[int(k)]
        if best is not None and coarse[int(k)] <= best[0]:
            break  # the coarse margin bounds the full one from above (on the same IK branch)
        r = path_reach(
            T,
            T_world_body,
            p,
            q,
            t_flange_tcp,
            stop_below=-math.inf if best is None else best[0],
            trunk=trunk,
        )
        if best is None or r.margin_m > best[0]:
            best = (r.margin_m, T[:3, 3].copy(), math.atan2(T[1, 0], T[0, 0]), clearance)
            why = f"{r.limit} at {100 * r.worst_phase:.0f} % of the path"
    if best is None:
        raise ParameterError(
            f"placement auto for {exercise}: no candidate base keeps "
            f"{MIN_TRUNK_CLEARANCE_M * 100:.0f} cm from the trunk"
        )
    margin, pos, yaw, clearance = best
    if margin < MIN_MARGIN_M:
        raise ParameterError(
            f"placement auto for {exercise}: no robot base of {tried} reaches the whole path with "
            f"{MIN_MARGIN_M * 1e3:.0f} mm to spare (best margin {margin * 1e3:.1f} mm: {why})"
        )
    off = pos - seat_p
    return Placement(
        (float(pos[0]), float(pos[1]), float(pos[2])),
        math.degrees(yaw),
        (float(off[0]), float(off[1]), float(off[2])),
        float(margin),
        float(clearance),
        tried,
    )
