"""``rehab bench learning``: DMP fit and corridor query against movement_primitives and gmr.

Everything is measured in one run, on the same 1000-sample 6-DoF demonstration
(:func:`rehablfd.learning.synthetic.demonstration`, shoulder rotation, 6 s) and the same GMM.
Times are medians over repetitions (``time.perf_counter``); the peers are imported here only
(benchmark-only dependencies, the ``dev`` extra).
"""

from __future__ import annotations

import math
import statistics
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from rehablfd.errors import MissingDependencyError

DEMO_LIMB_LENGTH_M = 0.61
PATIENT_LIMB_LENGTHS_M = (0.50, 0.53, 0.55, 0.61)


def _median_s(fn: Callable[[], Any], reps: int, inner: int = 1) -> float:
    """Median wall time of ``fn`` [s per call], ``reps`` samples of ``inner`` calls each."""
    samples = []
    for _ in range(reps):
        t0 = time.perf_counter()
        for _ in range(inner):
            fn()
        samples.append((time.perf_counter() - t0) / inner)
    return statistics.median(samples)


def _peers() -> tuple[Any, Any]:
    try:
        from gmr import GMM
        from movement_primitives.dmp import CartesianDMP as PeerDMP
    except ImportError as exc:
        raise MissingDependencyError(
            f"benchmark 'learning' compares against '{exc.name}': install the dev extra "
            "(pip install -e '.[dev]')"
        ) from exc
    return PeerDMP, GMM


def _learning(quick: bool, peer_dmp: Any) -> dict[str, Any]:
    from rehablfd.geometry import quaternion as quat
    from rehablfd.learning import synthetic
    from rehablfd.learning.dmp import CartesianDMP, DmpParams

    demo = synthetic.demonstration("shoulder_rotation", n_samples=1000, duration=6.0)
    params = DmpParams()
    reps = 3 if quick else 15
    learn_s = _median_s(lambda: CartesianDMP.fit(demo, DEMO_LIMB_LENGTH_M, params), reps)
    t = demo.times
    y = np.hstack((demo.positions / DEMO_LIMB_LENGTH_M, demo.quaternions))
    peer = peer_dmp(execution_time=t[-1], dt=t[1] - t[0], n_weights_per_dim=params.n_basis)
    peer_s = _median_s(
        lambda: peer.imitate(t, y, regularization_coefficient=params.regularisation),
        max(2, reps // 3),
    )
    dmp = CartesianDMP.fit(demo, DEMO_LIMB_LENGTH_M, params)
    out = dmp.rollout(DEMO_LIMB_LENGTH_M)
    pos_err = np.linalg.norm(out.positions - demo.positions, axis=1)
    ang_err = np.degrees(quat.angle_between(out.quaternions, demo.quaternions))
    t0 = time.perf_counter()
    paths = {L: dmp.reference_path(L) for L in PATIENT_LIMB_LENGTHS_M}
    path_ms = 1e3 * (time.perf_counter() - t0) / len(paths)
    ratios = np.array([p.length() / L for L, p in paths.items()])
    path = paths[0.55]
    phases = np.random.default_rng(0).uniform(dmp.s_end, 1.0, 64).tolist()
    it = iter(phases * 10_000)
    sample_s = _median_s(lambda: path.sample(next(it)), reps, 200)
    return {
        "learn_ms": 1e3 * learn_s,
        "learn_ms_movement_primitives": 1e3 * peer_s,
        "learn_speedup_vs_movement_primitives": peer_s / learn_s,
        "reproduction_pos_rms_mm": 1e3 * float(np.sqrt(np.mean(pos_err**2))),
        "reproduction_ang_rms_deg": float(np.sqrt(np.mean(ang_err**2))),
        "reach_ratio_spread_pct": 100.0 * float(np.ptp(ratios) / ratios.mean()),
        "reference_path_build_ms": path_ms,
        "reference_sample_us": 1e6 * sample_s,
    }


def _corridor(quick: bool, peer_gmm: Any) -> dict[str, Any]:
    from rehablfd.learning.force_model import ForceModel

    rng = np.random.default_rng(0)
    s = rng.uniform(0.01, 1.0, 1000)
    f = 12.0 + 5.0 * np.sin(2.0 * np.pi * s) + rng.normal(0.0, 0.5, s.shape)
    ForceModel.from_samples(s[:100], f[:100], max_components=1)  # import scikit-learn first
    t0 = time.perf_counter()
    model = ForceModel.from_samples(s, f, max_components=5, random_state=0)
    fit_ms = 1e3 * (time.perf_counter() - t0)
    corridor = model.exact_corridor()  # the query the loop can use: exact GMR, no table
    table = model.corridor()
    peer = peer_gmm(
        model.n_components, priors=model.priors, means=model.means, covariances=model.covariances
    )
    phases = rng.uniform(0.02, 0.99, 64).tolist()
    it = iter(phases * 10_000)
    reps = 3 if quick else 15
    ours_s = _median_s(lambda: corridor.limits(next(it)), reps, 500)
    table_s = _median_s(lambda: table.limits(next(it)), reps, 500)
    peer_s = _median_s(lambda: peer.condition([0], [next(it)]).to_mvn(), max(2, reps // 3), 20)
    worst = worst_table = 0.0
    for x in phases:
        mvn = peer.condition([0], [x]).to_mvn()
        m_ref, sd_ref = float(mvn.mean[0]), math.sqrt(float(mvn.covariance[0, 0]))
        m, sd = corridor.mean_sigma(x)
        worst = max(worst, abs(m / m_ref - 1.0), abs(sd / sd_ref - 1.0))
        mt, sdt = table.mean_sigma(x)
        worst_table = max(worst_table, abs(mt / m_ref - 1.0), abs(sdt / sd_ref - 1.0))
    return {
        "force_model_fit_ms": fit_ms,
        "force_model_components": model.n_components,
        "corridor_query_us": 1e6 * ours_s,
        "corridor_query_us_gmr": 1e6 * peer_s,
        "corridor_query_speedup_vs_gmr": peer_s / ours_s,
        "gmr_max_relative_difference": worst,
        "corridor_table_query_us": 1e6 * table_s,
        "corridor_table_max_relative_difference": worst_table,
    }


def run(quick: bool = False) -> dict[str, Any]:
    """Figures of the learning layer, measured in this run (``quick``: fewer repetitions)."""
    peer_dmp, peer_gmm = _peers()
    return {**_learning(quick, peer_dmp), **_corridor(quick, peer_gmm)}
