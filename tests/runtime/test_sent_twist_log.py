"""The log records the twist the backend sent (after its own clipping), not the one requested."""

import numpy as np
import pytest

from rehablfd.backends.ideal import IdealKinematicBackend
from rehablfd.control.modes import passive
from rehablfd.control.params import ControllerParams
from rehablfd.geometry import frames
from rehablfd.geometry import quaternion as quat
from rehablfd.learning.dmp import CartesianDMP
from rehablfd.learning.synthetic import demonstration
from rehablfd.runtime import ModeCode, Outcome, SessionSetup, run_session

LIMB_M = 0.55
#: the clipping backend's linear speed cap [m/s], well under what the path asks (~0.1 m/s)
CAP_M_S = 0.02
#: a logged velocity equals the sent one rotated to the body frame to this [m/s]
SENT_ATOL_M_S = 1e-12


class ClippingBackend(IdealKinematicBackend):
    """An ideal robot that clips the linear speed to :data:`CAP_M_S` and says so in ``send``'s
    return value, as the UR5e and MuJoCo backends do."""

    def __init__(self, *args, **kw):
        super().__init__(*args, **kw)
        self.requested: list[np.ndarray] = []

    def send(self, twist, acceleration):
        tw = np.array(twist, dtype=float)
        self.requested.append(tw.copy())
        speed = float(np.linalg.norm(tw[:3]))
        if speed > CAP_M_S:
            tw[:3] *= CAP_M_S / speed
        return super().send(tw, acceleration)


@pytest.fixture(scope="module")
def clipped_session():
    demo = demonstration("elbow_flexion", n_samples=400, duration=2.0, limb_length=0.61)
    path = CartesianDMP.fit(demo, 0.61).reference_path(LIMB_M)
    T = frames.from_pose([0.45, -0.2, 0.3], quat.from_rotvec([0.0, 0.0, np.deg2rad(120.0)]))
    start = path.sample(path.s_start)
    backend = ClippingBackend(
        frames.apply(T, start.position),
        quat.multiply(quat.from_matrix(T[:3, :3]), start.quaternion),
    )
    params = ControllerParams(mode=passive(1.0), tau=2.0)
    setup = SessionSetup(path=path, corridor=None, params=params, T_base_body=T, max_duration_s=1.0)
    with backend:
        result = run_session(backend, setup)
    return result, backend, T


def test_the_log_holds_the_clipped_twist_not_the_requested_one(clipped_session):
    result, backend, T = clipped_session
    logged = np.column_stack([result.log["vx"], result.log["vy"], result.log["vz"]])
    sent_body = np.asarray(backend.sent)[:, :3] @ T[:3, :3]  # rows: R_body_base @ v_base
    requested = np.linalg.norm(np.asarray(backend.requested)[:, :3], axis=1)
    assert logged.shape == sent_body.shape
    assert requested.max() > 2.0 * CAP_M_S  # the backend did clip: the test can tell them apart
    np.testing.assert_allclose(logged, sent_body, atol=SENT_ATOL_M_S)
    assert np.linalg.norm(logged, axis=1).max() <= CAP_M_S * (1.0 + 1e-9)


def test_outcome_and_mode_codes_are_typed(clipped_session):
    result, _, _ = clipped_session
    assert isinstance(result.outcome, Outcome)
    assert result.outcome in (Outcome.TIMEOUT, Outcome.HALTED, Outcome.COMPLETED)
    assert result.outcome == result.outcome.value  # stored and JSON values stay the plain strings
    assert set(np.unique(result.log["state"])) <= {float(c) for c in ModeCode}
