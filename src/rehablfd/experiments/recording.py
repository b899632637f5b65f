"""The runtime hook of a simulated session and the merging of repetitions.

:class:`Recorder` is called after every control step: it tells the simulated patient where the
path goes (the unit tangent in the world frame, progress, repetition — what its behaviours push
along) and samples the ground truth at 50 Hz.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rehablfd.control.types import StepResult
from rehablfd.geometry import frames
from rehablfd.runtime import Outcome, SessionResult

Array = NDArray[np.float64]

#: ground truth is recorded every this many control steps (50 Hz at 500 Hz)
GROUND_TRUTH_EVERY = 10


class Recorder:
    """The runtime hook: feeds the behaviour context and samples the ground truth."""

    def __init__(
        self, world: Any, T_world_body_true: Array, R_world_body: Array, every: int
    ) -> None:
        self.world = world
        self.R_world_body = R_world_body
        self.every = every
        self.repetition = 0
        self._n = 0
        self.rows: list[list[float]] = []
        self.joint_names: list[str] = list(world.patient_joint_angles().keys())
        self._T_body_world = frames.invert(T_world_body_true)

    def __call__(self, reading: Any, result: StepResult) -> None:
        d = result.diagnostics
        u = d.u_t
        u_world = (
            self.R_world_body @ np.array(u, dtype=float)
            if all(math.isfinite(x) for x in u)
            else np.zeros(3)
        )
        self.world.set_behaviour_context(
            u_world, d.progress if math.isfinite(d.progress) else 0.0, self.repetition
        )
        self._n += 1
        if self._n % self.every != 1 and self.every > 1:
            return
        w = self.world
        tcp_world = frames.apply(w.T_world_base, np.asarray(reading.tcp_position, dtype=float))
        tcp_body = frames.apply(self._T_body_world, tcp_world)
        angles = w.patient_joint_angles()
        wrist_body = frames.apply(self._T_body_world, w.wrist_pose_world()[0])
        self.rows.append(
            [
                result.state.t,
                *wrist_body.tolist(),
                *tcp_body.tolist(),
                d.progress,
                float(self.repetition),
                *(angles[n] for n in self.joint_names),
            ]
        )

    def arrays(self) -> dict[str, Array]:
        a = np.asarray(self.rows, dtype=float).reshape(-1, 9 + len(self.joint_names))
        out = {
            "t": a[:, 0],
            "wrist_body": a[:, 1:4],
            "tcp_body": a[:, 4:7],
            "progress": a[:, 7],
            "repetition": a[:, 8],
        }
        for i, n in enumerate(self.joint_names):
            out[n] = a[:, 9 + i]
        return out


def merge_results(results: list[SessionResult]) -> SessionResult:
    if len(results) == 1:
        return results[0]
    last = next((r for r in results if r.outcome != Outcome.COMPLETED), results[-1])
    log = {k: np.concatenate([r.log[k] for r in results]) for k in results[0].log}
    return SessionResult(
        outcome=last.outcome,
        halt_reason=last.halt_reason,
        events=[e for r in results for e in r.events],
        log=log,
        steps=sum(r.steps for r in results),
        overruns=sum(r.overruns for r in results),
        duration_s=sum(r.duration_s for r in results),
        compute_us={
            k: max(r.compute_us.get(k, math.nan) for r in results) for k in results[0].compute_us
        },
        final_state=results[-1].final_state,
    )
