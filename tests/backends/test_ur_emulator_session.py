"""The scripted check of issue 17: ``rehab emulate-ur5e`` + ``rehab calibrate`` + ``rehab run
--robot ur5e --host 127.0.0.x`` with the real ur_rtde, compared with ``rehab run --robot sim``
of the same exercise and patient (passive), and with ``rehab simulate`` of the same exercise and
patient (assisted, resistive: the patient pushes along the path); and a fault during a session,
recorded as failed with its reason.

Timing limits are loosened for the shared machine (--stale-after 100 ms, --max-period-gap 250 ms;
the robot's defaults are 10 / 20 ms, docs/robot.md); the session's figures must not depend on
the loop's speed (runtime.StepClock)."""

from __future__ import annotations

import csv
import json
import sqlite3
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("rtde_control")
pytest.importorskip("mujoco")

from emulator_harness import emulator_env, running_emulator

from rehablfd.learning.dmp import CartesianDMP
from rehablfd.learning.exercise import Exercise, save_exercise
from rehablfd.learning.synthetic import demonstration

LIMB_M = 0.55
RUN_DEADLINE_S = 240.0
LOOSE = ["--stale-after", "100", "--max-period-gap", "250"]
#: f_t below this counts as the patient pushing against the path [N] (the deadband is 2 N)
PUSHING_BACK_N = 2.0


def rehab(cwd: Path, *args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "rehablfd.cli.main", *args],
        capture_output=True,
        check=False,
        text=True,
        timeout=RUN_DEADLINE_S,
        env=emulator_env(),
        cwd=cwd,
    )


def run_on_emulator(
    d: Path,
    host: str,
    mode: str,
    calibration: str,
    registration: str,
    out: str,
    db: str,
    *extra: str,
    first_run: bool = True,
) -> subprocess.CompletedProcess[str]:
    """``rehab run EX.json --robot ur5e`` against the emulator at ``host`` for patient P1, with the
    handle's mass; ``first_run`` runs a first run at full speed (``--first-run-speed 1``), else at
    the default."""
    speed = ("--first-run-speed", "1") if first_run else ()
    return rehab(
        d,
        "run",
        "EX.json",
        "--robot",
        "ur5e",
        "--host",
        host,
        "--mode",
        mode,
        "--patient",
        "P1",
        "--calibration",
        calibration,
        "--registration",
        registration,
        "--handle-mass",
        "0.3",
        *speed,
        "--yes",
        "--out",
        out,
        "--db",
        db,
        *extra,
        *LOOSE,
    )


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    d = tmp_path_factory.mktemp("emulated-session")
    demo = demonstration(
        "elbow_flexion", n_samples=300, duration=2.0, limb_length=0.61, range_deg=40.0
    )
    save_exercise(
        d / "EX.json", Exercise("elbow flexion", CartesianDMP.fit(demo, 0.61), source="synthetic")
    )
    cal = rehab(
        d,
        "calibrate",
        "EX.json",
        "--mode",
        "passive",
        "--limb-length",
        str(LIMB_M),
        "--patient",
        "P1",
        "--repetitions",
        "1",
        "--no-plot",
        "--out",
        "MODEL.json",
    )
    assert cal.returncode == 0, cal.stderr
    return d


def figures(csv_path: Path) -> dict[str, float]:
    """Figures of a 500 Hz session log (``rehab run``'s repetition_N.csv, ``rehab simulate``'s log.csv)."""
    rows = list(csv.DictReader(csv_path.open()))
    a = {k: np.array([float(r[k]) for r in rows]) for k in rows[0]}
    err = np.sqrt(
        (a["x"] - a["x_ref"]) ** 2 + (a["y"] - a["y_ref"]) ** 2 + (a["z"] - a["z_ref"]) ** 2
    )
    ok = np.isfinite(a["tunnel_dev"])
    return {
        "duration_s": float(a["t"][-1] - a["t"][0]),
        "tunnel_max_m": float(np.nanmax(a["tunnel_dev"])),
        "tunnel_rms_m": float(np.sqrt(np.mean(a["tunnel_dev"][ok] ** 2))),
        "track_rms_m": float(np.sqrt(np.mean(err[ok] ** 2))),
        "force_mean_n": float(np.nanmean(a["f_norm"])),
        "force_peak_n": float(np.nanmax(a["f_norm"])),
        "pushing_back_share": float(np.mean(a["f_t"][ok] < -PUSHING_BACK_N)),
    }


@pytest.mark.slow
def test_a_passive_session_through_the_emulator_agrees_with_the_simulation(files):
    d = files
    with running_emulator(
        d,
        "--patient-limb-length",
        str(LIMB_M),
        "--exercise",
        "EX.json",
        "--registration-out",
        "REG.json",
        "--realtime",
        idle_timeout=20.0,
    ) as emu:
        run = run_on_emulator(
            d,
            emu.host,
            "passive",
            "MODEL.json",
            "REG.json",
            "DIR",
            "db.sqlite",
            "--repetitions",
            "2",
        )
    assert run.returncode == 0, run.stdout[-1500:] + run.stderr[-1500:]
    assert emu.returncode == 0
    doc = json.loads((d / "DIR" / "run.json").read_text())
    # the rest check before repetition 2 reads the relaxed arm back at the pose of the zeroing
    # (it stopped the session with 8.1 N of posture read as drift when it read it where
    # repetition 1 ended)
    assert [r["outcome"] for r in doc["repetitions"]] == ["completed", "completed"], run.stdout[
        -1500:
    ]
    assert "before repetition 2, at the start pose: force offset at rest" in run.stdout
    with sqlite3.connect(d / "db.sqlite") as db:
        assert db.execute("select backend, outcome from sessions").fetchall() == [
            ("ur5e", "completed")
        ]
    report = rehab(d, "report", "1", "--db", "db.sqlite", "--out", "REPORT.html")
    assert report.returncode == 0 and (d / "REPORT.html").stat().st_size > 10_000, report.stderr[
        -800:
    ]
    sim = rehab(
        d,
        "run",
        "EX.json",
        "--robot",
        "sim",
        "--mode",
        "passive",
        "--patient",
        "P1",
        "--calibration",
        "MODEL.json",
        "--registration",
        "REG.json",
        "--yes",
        "--out",
        "SIM",
        "--db",
        "sim.sqlite",
    )
    assert sim.returncode == 0, sim.stderr[-1500:]
    emulated, simulated = (
        figures(d / "DIR" / "repetition_1.csv"),
        figures(d / "SIM" / "repetition_1.csv"),
    )
    # same world, same controller; they differ by the emulator's wall-clock loop (StepClock) and
    # the F/T noise drawn in another order
    assert emulated["duration_s"] == pytest.approx(simulated["duration_s"], rel=0.05)
    assert emulated["tunnel_max_m"] == pytest.approx(simulated["tunnel_max_m"], abs=0.005)  # [m]
    assert emulated["track_rms_m"] == pytest.approx(simulated["track_rms_m"], abs=0.004)  # [m]
    assert emulated["force_mean_n"] == pytest.approx(simulated["force_mean_n"], abs=2.0)  # [N]


def active_session(d: Path, mode: str) -> dict[str, float]:
    """Calibrate in ``mode``, run one repetition through the emulator; the run's figures."""
    model = f"MODEL_{mode}.json"
    cal = rehab(
        d,
        "calibrate",
        "EX.json",
        "--mode",
        mode,
        "--limb-length",
        str(LIMB_M),
        "--patient",
        "P1",
        "--repetitions",
        "1",
        "--no-plot",
        "--out",
        model,
    )
    assert cal.returncode == 0, cal.stderr
    with running_emulator(
        d,
        "--patient-limb-length",
        str(LIMB_M),
        "--exercise",
        "EX.json",
        "--mode",
        mode,
        "--registration-out",
        f"REG_{mode}.json",
        "--realtime",
        idle_timeout=20.0,
    ) as emu:
        run = run_on_emulator(
            d, emu.host, mode, model, f"REG_{mode}.json", f"RUN_{mode}", f"{mode}.sqlite"
        )
    assert run.returncode == 0, run.stdout[-1500:] + run.stderr[-1500:]
    assert emu.returncode == 0
    doc = json.loads((d / f"RUN_{mode}" / "run.json").read_text())
    assert [r["outcome"] for r in doc["repetitions"]] == ["completed"]
    with sqlite3.connect(d / f"{mode}.sqlite") as db:
        assert db.execute("select backend, outcome, mode from sessions").fetchall() == [
            ("ur5e", "completed", mode)
        ]
    emulated = figures(d / f"RUN_{mode}" / "repetition_1.csv")
    # the patient pushes along the path, as it was told (before the view followed the speedL
    # command, it pushed backwards for much of the way back and the assisted session stalled)
    assert emulated["pushing_back_share"] <= 0.05, emulated
    return emulated


@pytest.mark.slow
def test_an_assisted_session_through_the_emulator_completes_and_agrees_with_rehab_simulate(files):
    """The emulated patient pushes along the path it infers from the TCP and the speedL command
    (emulator/patient_view.py); ``rehab simulate``'s patient along the controller's own tangent."""
    d = files
    emulated = active_session(d, "assisted")
    sim = rehab(
        d,
        "simulate",
        "EX.json",
        "--mode",
        "assisted",
        "--limb-length",
        str(LIMB_M),
        "--calibration",
        "MODEL_assisted.json",
        "--repetitions",
        "1",
        "--no-plots",
        "--out",
        "SIM_assisted",
    )
    assert sim.returncode == 0, sim.stderr[-1500:]
    assert json.loads((d / "SIM_assisted" / "summary.json").read_text())["outcome"] == "completed"
    simulated = figures(d / "SIM_assisted" / "log.csv")
    # the bounds hold the differences measured on a loaded 2-core machine (docs/robot.md, "The
    # emulator against rehab simulate") with a margin; they come from the patient's inferred phase
    # (it lags the controller's by the tracking error, more with the command's latency under load),
    # the zeroing with the relaxed arm on the handle (rehab run), the wall-clock loop, the F/T noise
    assert emulated["duration_s"] == pytest.approx(simulated["duration_s"], rel=0.10)
    assert emulated["tunnel_rms_m"] == pytest.approx(simulated["tunnel_rms_m"], abs=0.004)  # [m]
    assert emulated["tunnel_max_m"] == pytest.approx(simulated["tunnel_max_m"], abs=0.006)  # [m]
    assert emulated["force_peak_n"] == pytest.approx(simulated["force_peak_n"], abs=3.0)  # [N]
    assert emulated["force_mean_n"] == pytest.approx(simulated["force_mean_n"], abs=2.0)  # [N]


@pytest.mark.slow
def test_a_resistive_session_through_the_emulator_completes(files):
    """20 s of real time (the resistive pace); its agreement with ``rehab simulate`` is measured in
    docs/robot.md, not repeated here for CI's time."""
    emulated = active_session(files, "resistive")
    assert emulated["force_peak_n"] < 50.0  # [N] the hard limit was never reached


@pytest.mark.slow
def test_a_protective_stop_mid_session_is_recorded_as_failed_with_its_reason(files):
    d = files
    with running_emulator(
        d,
        "--patient-limb-length",
        str(LIMB_M),
        "--exercise",
        "EX.json",
        "--registration-out",
        "REG2.json",
        "--fault",
        "protective-stop@1.0",
        idle_timeout=20.0,
    ) as emu:
        run = run_on_emulator(
            d,
            emu.host,
            "passive",
            "MODEL.json",
            "REG2.json",
            "FAULT",
            "fault.sqlite",
            first_run=False,
        )
    assert run.returncode == 1
    assert "Traceback" not in run.stderr
    rep = json.loads((d / "FAULT" / "run.json").read_text())["repetitions"][-1]
    assert rep["outcome"] == "halted"
    assert "PROTECTIVE_STOP" in rep["halt_reason"] or "script stopped" in rep["halt_reason"]
    with sqlite3.connect(d / "fault.sqlite") as db:
        ((outcome, reason),) = db.execute("select outcome, halt_reason from sessions").fetchall()
    assert outcome == "halted" and reason == rep["halt_reason"]
    assert emu.stats()["final_tcp_speed"] < 0.005
