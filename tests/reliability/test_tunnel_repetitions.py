"""Tunnel deviation over repetitions: each exercise starts at the start pose (the approach), so
the deviation does not depend on how many repetitions came before (docs/reliability.md)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rehablfd.backends.ideal import IdealKinematicBackend
from rehablfd.control.approach import START_TOL_M
from rehablfd.control.modes import passive
from rehablfd.control.params import ControllerParams
from rehablfd.learning.dmp import CartesianDMP
from rehablfd.learning.synthetic import demonstration
from rehablfd.runtime import SessionSetup, run_session

REPETITIONS = 10
#: the demonstration's duration [s] (short: ten repetitions on the ideal robot)
DEMO_S = 1.0
#: two repetitions' deviations may differ by the approach's tolerance plus rounding [m]
REPEAT_ATOL_M = START_TOL_M + 1e-4


@pytest.fixture(scope="module")
def path():
    # a 20° rotation: 0.2 m out and back in 1 s, under the 0.25 m/s speed cap
    demo = demonstration(
        "shoulder_rotation", n_samples=200, duration=DEMO_S, limb_length=0.61, range_deg=20.0
    )
    return CartesianDMP.fit(demo, 0.61).reference_path(0.61)


def _repetitions(path, force_n, n=REPETITIONS, **kw):
    """``n`` repetitions on the ideal robot with a constant force on the handle [N] (base = body
    frame); per repetition the controller's largest, first and last tunnel deviation [m]."""
    start = path.sample(path.s_start)
    force = np.concatenate([np.asarray(force_n, dtype=float), np.zeros(3)])
    backend = IdealKinematicBackend(
        start.position, start.quaternion, force_script=lambda t, p, q: force
    )
    params = ControllerParams(mode=passive(1.0), tau=DEMO_S, k_restore=0.0, **kw)
    setup = SessionSetup(path, None, params, np.eye(4), max_duration_s=20.0)
    worst, first, last = [], [], []
    with backend:
        for _ in range(n):
            r = run_session(backend, setup)
            assert r.outcome == "completed", r.halt_reason
            dev = np.asarray(r.log["tunnel_dev"])
            worst.append(float(np.nanmax(dev)))
            first.append(float(dev[0]))
            last.append(float(dev[-1]))
    return np.array(worst), np.array(first), np.array(last)


@settings(max_examples=2, deadline=None)
@given(fx=st.floats(1.0, 4.0), fz=st.floats(-4.0, 4.0))
def test_deviation_does_not_grow_with_repetitions(path, fx, fz):
    """A sustained force integrates through the admittance (k_restore = 0, the paper's law): the
    deviation within a repetition is A·f_o·t, the same in every repetition."""
    worst, _, _ = _repetitions(path, (fx, 0.0, fz))
    assert np.ptp(worst) <= REPEAT_ATOL_M, worst


def test_without_the_approach_the_offset_is_carried_over(path):
    """The cause, measured: a repetition starts where the last one ended, off the path by the last
    one's final deviation (its first sample, before the approach brings it back)."""
    worst, first, last = _repetitions(path, (8.0, 0.0, 0.0), n=3)
    assert first[1] == pytest.approx(last[0], abs=1e-5)
    assert first[1] > 2 * START_TOL_M
    assert worst[2] < worst[0] + REPEAT_ATOL_M


@pytest.mark.slow
def test_mujoco_deviation_is_bounded_over_repetitions():
    """The simulated patient relaxed over 3 passive shoulder rotations with the paper's law
    (k_restore = 0): each repetition's deviation within 1.5 mm of the others (before: 3.7, 6.9,
    10.0 mm, growing by the previous one's end)."""
    from rehablfd.experiments.common import SuiteConfig
    from rehablfd.experiments.session import simulate_session

    spec = SuiteConfig().spec("shoulder_rotation")
    s = simulate_session(
        spec.exercise(0.61),
        mode="passive",
        scenario="nominal",
        repetitions=3,
        alpha=1.0,
        k_restore=0.0,
        joint_holds=dict(spec.holds),
    )
    assert s.summary["outcome"] == "completed", s.summary["halt_reason"]
    worst = [float(np.nanmax(r.log["tunnel_dev"])) for r in s.repetition_results]
    assert max(worst) - min(worst) < 1.5e-3, worst
