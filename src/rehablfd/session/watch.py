"""A simulated session under the trunk watch (docs/registration.md, "Trunk watch"): the wrist
camera's renders of the patient (:class:`rehablfd.sim.cameras.wrist.watch.SimTrunkCamera`) measured
every ``period_s``, the robot stopped when the trunk moves beyond the limits."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rehablfd.backends.factory import make_backend
from rehablfd.registration.handeye import HandEye
from rehablfd.registration.trunk_watch import TrunkWatch, TrunkWatchConfig
from rehablfd.runtime import LogSink, SessionResult, SessionSetup
from rehablfd.session import plan
from rehablfd.session.run import run_repetitions

Array = NDArray[np.float64]


def watched_session(
    world: Any,
    exercise: Any,
    T_base_body_ref: Array,
    hand_eye: HandEye,
    *,
    motion: Callable[[Any], Any] | None = None,
    config: TrunkWatchConfig | None = None,
    alpha: float = 1.0,
    sink: LogSink | None = None,
) -> tuple[SessionResult, TrunkWatch]:
    """Run ``exercise`` (passive, speed factor ``alpha``) on ``world`` with the trunk watch;
    ``(SessionResult, watch)``. ``motion(world)`` gives the rendered trunk's movement
    (:func:`rehablfd.sim.cameras.wrist.watch.yaw_turn`).

    The world is reset with the TCP at the path's start (body frame of ``T_base_body_ref``).
    """
    from rehablfd.sim.cameras.wrist.watch import SimTrunkCamera

    path = plan.reference_path(exercise, float(world.patient.limb_length))
    params = plan.build_params("passive", plan.controller_tau(exercise), {"alpha": alpha})
    p, q = plan.start_in_rest_frame(
        np.asarray(world.T_base_body, float), T_base_body_ref, path.sample(path.s_start)
    )
    world.reset(p, q)
    camera = SimTrunkCamera(world, hand_eye, motion(world) if motion is not None else None)
    watch = TrunkWatch(T_base_body_ref, camera, config, sink)
    nominal_s = plan.controller_tau(exercise) / plan.nominal_kappa(params, 0.0)
    setup = SessionSetup(
        path=path,
        corridor=None,
        params=params,
        T_base_body=T_base_body_ref,
        max_duration_s=plan.duration_limit_s(nominal_s),
    )
    try:
        with make_backend("mujoco", world=world) as backend:
            (result,) = run_repetitions(
                backend, setup, 1, sink=sink, hook=watch.hook, should_stop=watch.should_stop
            )
    finally:
        camera.close()
    return result, watch
