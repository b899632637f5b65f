"""A recorded session renders to a self-contained report through the CLI."""

import numpy as np

from rehablfd.backends.ideal import IdealKinematicBackend
from rehablfd.cli.main import main
from rehablfd.control.modes import passive
from rehablfd.control.params import ControllerParams
from rehablfd.learning.dmp import CartesianDMP
from rehablfd.learning.synthetic import demonstration
from rehablfd.runtime import SessionSetup, run_session
from rehablfd.store import SessionStore


def test_report_of_a_recorded_session(tmp_path, capsys):
    path = CartesianDMP.fit(
        demonstration("shoulder_abduction", n_samples=300, duration=3.0), 0.61
    ).reference_path(0.55)
    start = path.sample(1.0)
    backend = IdealKinematicBackend(start.position, start.quaternion)
    db = tmp_path / "db.sqlite3"
    with SessionStore.open(db) as store:
        w = store.start_session(mode="passive", params={"alpha": 1.0}, backend="ideal")
        setup = SessionSetup(
            path, None, ControllerParams(mode=passive(1.0), tau=3.0), np.eye(4), 20.0
        )
        result = run_session(backend, setup, sink=w)
        w.finish(result.outcome, summary={"duration_s": result.duration_s})
        sid = w.session_id
    out = tmp_path / "r.html"
    assert main(["report", str(sid), "--db", str(db), "--out", str(out)]) == 0
    html = out.read_text()
    assert html.count("data:image/png;base64,") == 2
    assert "http" not in html.replace("http-equiv", "")  # nothing fetched from the network
    assert main(["report", "999", "--db", str(db), "--out", str(out)]) == 1
    assert "no such session" in capsys.readouterr().err


def test_collapse_events():
    from rehablfd.report.session_report import collapse_events

    ev = [
        (0.0, "violation", "a"),
        (1.0, "pace_capped", "x"),
        (1.2, "pace_capped", "y"),
        (1.9, "pace_capped", "z"),
        (2.5, "pace_capped", "w"),
        (3.0, "finished", ""),
    ]
    out = collapse_events(ev)
    assert [k for _, k, _ in out] == ["violation", "pace_capped", "pace_capped", "finished"]
    assert "×3" in out[1][2]
