"""Stage 2b: place the elbow and the wrist on their pixel rays from the depth readings, the bone
lengths, continuity and the limb axes fitted to the arm's depth points, with the arm modelled as
capsules for the surface offsets and self-occlusion (:mod:`~rehablfd.perception.bones`,
:mod:`~rehablfd.perception.limb_surface`, :mod:`~rehablfd.perception.arm_fit`)."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from rehablfd.perception.arm_fit import ArmFitParams, fit_arm_points, pack_axes
from rehablfd.perception.bones import RaySolve, bone_length, repair_bone, solve_on_rays
from rehablfd.perception.limb_surface import ArmCapsules, joint_offsets, palm_offset
from rehablfd.perception.reconstruct.params import Array, ReconstructParams, kp

#: the arm's bones, parent joint first
CHAIN = (("shoulder", "elbow"), ("elbow", "wrist"))

#: the limb axes fitted per frame: (m, 2, 6), upper arm then forearm, each a point [m] and a unit
#: direction; NaN where there is none
Axes = Array


def fit_limb_axes(points: NDArray[np.float32], out: Array, arm: str, params: ArmFitParams) -> Axes:
    """(m, 2, 6) upper-arm and forearm axes (point [m], unit direction; NaN: none) of each kept
    frame's depth points (m, 2, P, 4), started from the lifted bones of ``out`` (m, k, 3)."""
    ks = [kp(f"{arm}_{j}") for j in ("shoulder", "elbow", "wrist")]
    axes = np.full((len(points), 2, 6), np.nan)
    for i in np.flatnonzero(np.any(np.isfinite(points[:, :, 0, 0]), axis=1)):
        axes[i] = pack_axes(fit_arm_points(points[i], tuple(out[i, ks]), params))  # type: ignore[arg-type]
    return axes


def solve_bone(
    parents: Array,
    reading: Array,
    times: Array,
    length: float,
    rays: RaySolve,
    occluded: NDArray[np.bool_] | None = None,
    parent_sigma: Array | None = None,
    focal_px: float | None = None,
    axes: tuple[tuple[Array, Array], ...] = (),
) -> tuple[Array, Array]:
    """:func:`solve_on_rays`, twice: the bone length re-measured on the frames whose reading agrees."""
    for _ in range(2):
        solved, inlier, sigma = solve_on_rays(
            parents, reading, times, length, rays, occluded, parent_sigma, focal_px, axes
        )
        if occluded is not None:
            inlier &= ~occluded
        length = bone_length(parents, solved, inlier) if inlier.sum() >= 3 else length
    return solved, sigma


class _ArmSolve:
    """What the passes of :func:`place_arm` share: the readings each joint was solved from, the
    bones' median lengths and the spread of the elbow's range along its ray."""

    def __init__(
        self,
        out: Array,
        times: Array,
        focal_px: float,
        params: ReconstructParams,
        axes: Axes | None,
    ) -> None:
        self.out, self.times, self.focal_px, self.params, self.axes = (
            out,
            times,
            focal_px,
            params,
            axes,
        )
        self.readings: dict[str, Array] = {}
        self.lengths: dict[str, float] = {}
        self.sigma: Array | None = None  # spread of the parent's range along its ray [m]

    def parent_sigma(self, child: str) -> Array | None:
        return self.sigma if child == "wrist" and self.params.propagate_sigma else None

    def axis_terms(self, child: str) -> tuple[tuple[Array, Array], ...]:
        if self.axes is None:
            return ()
        segs = [
            i
            for i, seg in enumerate(("upper_arm", "forearm"))
            if f"{child}/{seg}" in self.params.axis_cost
        ]
        return tuple((self.axes[:, i, :3], self.axes[:, i, 3:]) for i in segs)

    def solve(
        self,
        rays: RaySolve,
        parent: str,
        child: str,
        reading: Array,
        length: float,
        occluded: NDArray[np.bool_] | None = None,
    ) -> None:
        """The ``child`` joint of ``out`` solved on its rays from ``reading`` (m, 3) [m]."""
        arm = self.params.arm
        pk, ck = kp(f"{arm}_{parent}"), kp(f"{arm}_{child}")
        self.out[:, ck], self.sigma = solve_bone(
            self.out[:, pk],
            reading,
            self.times,
            length,
            rays,
            occluded,
            self.parent_sigma(child),
            self.focal_px,
            self.axis_terms(child),
        )


def _repair_and_solve(solve: _ArmSolve) -> tuple[int, dict[int, NDArray[np.bool_]]]:
    """Steps 1 and 2 of :func:`place_arm`, elbow then wrist."""
    out, params = solve.out, solve.params
    dropped_by: dict[int, NDArray[np.bool_]] = {}
    repaired = 0
    for parent, child in CHAIN:
        pk, ck = kp(f"{params.arm}_{parent}"), kp(f"{params.arm}_{child}")
        reading = out[:, ck].copy()
        out[:, ck], bad, med = repair_bone(out[:, pk], reading, solve.times, params.bones)
        dropped = bad & ~np.all(np.isfinite(out[:, ck]), axis=1)
        reading[dropped] = np.nan
        solve.readings[child], solve.lengths[child], dropped_by[ck] = reading, med, dropped
        repaired += int((bad & ~dropped).sum())
        if params.rays is not None:
            solve.solve(params.rays, parent, child, reading, med)
    return repaired, dropped_by


def _capsule_pass(
    solve: _ArmSolve, from_bone: NDArray[np.bool_], rays: RaySolve, capsules: ArmCapsules
) -> None:
    """Step 3 of :func:`place_arm`, once: the capsules' offsets and occlusion, then solve again."""
    out, params = solve.out, solve.params
    arm = params.arm
    sk, ek, wk = (kp(f"{arm}_{j}") for j in ("shoulder", "elbow", "wrist"))
    off = dict(zip(("elbow", "wrist"), joint_offsets(out[:, sk], out[:, ek], out[:, wk], capsules)))
    wide = (
        dict(
            zip(
                ("elbow", "wrist"),
                joint_offsets(out[:, sk], out[:, ek], out[:, wk], params.occlusion_capsules),
            )
        )
        if params.occlusion_capsules is not None
        else dict(off)
    )
    if params.palm is not None:
        plate = palm_offset(
            out[:, ek], out[:, wk], out[:, kp("index_mcp")], out[:, kp("pinky_mcp")], params.palm
        )
        wide["wrist"] = np.fmax(wide["wrist"], plate)
    for parent, child in CHAIN:
        ck = kp(f"{arm}_{child}")
        r_const = params.offsets.for_keypoint(f"{arm}_{child}")
        o = np.where(np.isfinite(off[child]), off[child], r_const)
        # a reading taken from the bone's own surface (observe) is the joint's, not the occluder's
        ow = np.where(np.isfinite(wide[child]), wide[child], r_const)
        occ = (ow > r_const + params.occlusion_margin_m) & ~from_bone[:, ck]
        o = np.where(from_bone[:, ck] | occ, r_const, o)
        r = solve.readings[child]
        t_centre = np.linalg.norm(r, axis=1)
        relifted = r * ((t_centre - r_const + o) / t_centre)[:, None]
        solve.solve(rays, parent, child, relifted, solve.lengths[child], occ)


def place_arm(
    out: Array,
    times: Array,
    from_bone: NDArray[np.bool_],
    focal_px: float,
    params: ReconstructParams,
    axes: Axes | None = None,
) -> tuple[int, dict[int, NDArray[np.bool_]]]:
    """Elbow, then wrist of ``out`` (m, k, 3) (in place): bone repair, then the ray solve.

    1. :func:`~rehablfd.perception.bones.repair_bone` drops readings that would have to move
       farther than a body can (something in front of the arm) and gives the median length;
    2. :func:`~rehablfd.perception.bones.solve_on_rays` with the constant surface offsets;
    3. ``capsule_iterations`` times: the capsule model (:mod:`~rehablfd.perception.limb_surface`)
       of the skeleton found so far gives each reading its surface-to-centre offset, and marks the
       frames where the arm itself lies in front of the joint (the reading there only bounds the
       range) unless observe took the depth from the bone's own surface; solve again.

    Returns (readings moved onto the bone sphere by the repair, {keypoint: dropped frames}).
    """
    solve = _ArmSolve(out, times, focal_px, params, axes)
    repaired, dropped_by = _repair_and_solve(solve)
    if params.rays is None or params.capsules is None:
        return repaired, dropped_by
    for _ in range(params.capsule_iterations):
        _capsule_pass(solve, from_bone, params.rays, params.capsules)
    return repaired, dropped_by
