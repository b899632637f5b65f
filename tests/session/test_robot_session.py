"""The operator flow (``rehab run``) on the UR5e backend over the ur_rtde STAND-IN: refusals before
connecting, dry run sends nothing, confirmation, reduced-speed first run, every exit stops."""

from __future__ import annotations

import numpy as np
import pytest
from fake_rtde import FakeUrController
from run_files import LIMB_M, PATIENT, write_run_files

from rehablfd.backends.ur5e.config import UrConfig
from rehablfd.backends.ur5e.rtde import UrRtdeBackend
from rehablfd.cli import cmd_run
from rehablfd.cli.main import main
from rehablfd.errors import HardwareError, InputFileError, ParameterError, RehabError
from rehablfd.files import file_sha256
from rehablfd.geometry import frames
from rehablfd.learning.exercise import load_calibration, save_calibration, save_force_model
from rehablfd.session.files import load_registration
from rehablfd.session.plan import first_run_params
from rehablfd.session.run import RunOptions, prepare, run_robot_session
from rehablfd.store import SessionStore

HOST = "192.0.2.20"  # TEST-NET-1, never contacted


@pytest.fixture(scope="module")
def exercise_files(tmp_path_factory):
    f = write_run_files(tmp_path_factory.mktemp("run"))
    return f.exercise, f.calibration, f.registration, f.model


def options(files, **kw):
    ex, cal, reg, _ = files
    base = {
        "exercise": ex,
        "patient_id": PATIENT,
        "calibration": cal,
        "registration": reg,
        "alpha": 1.0,
        "max_duration_s": 20.0,
    }
    base.update(kw)
    return RunOptions(**base)


def fake_factory(controller):
    made = []

    def make(factor, prep):
        cfg = UrConfig(host=HOST, stop_settle_s=0.02)
        b = UrRtdeBackend(
            cfg.scaled(factor) if factor < 1 else cfg,
            controller.control_factory,
            controller.receive_factory,
            clock=controller.clock,
            sleep=controller.sleep,
        )
        made.append(b)
        return b, None

    return make, made


def yes(_):
    return "y"


# -- files -------------------------------------------------------------------------------------


def test_calibration_must_name_this_patient_and_this_exercise(exercise_files, tmp_path):
    ex, cal, _, model = exercise_files
    sha = file_sha256(ex)
    assert load_calibration(cal, PATIENT, sha).n_components == model.n_components
    with pytest.raises(InputFileError, match="made for patient 'P07', not 'P08'"):
        load_calibration(cal, "P08", sha)
    with pytest.raises(InputFileError, match="another exercise file"):
        load_calibration(cal, PATIENT, "0" * 64)
    bare = tmp_path / "bare.json"
    save_force_model(
        bare, model
    )  # a plain force-model file says nothing about whom it was made for
    with pytest.raises(InputFileError, match="does not say which patient"):
        load_calibration(bare, PATIENT, sha)


def test_simulation_checks_the_same_binding_to_the_exercise(exercise_files, tmp_path):
    """simulate --calibration took a force model of another exercise (37 reversals, a timeout)
    while run refused it: one check, the patient left out for the simulated one."""
    ex, cal, _, model = exercise_files
    sha = file_sha256(ex)
    assert (
        load_calibration(cal, None, sha).n_components == model.n_components
    )  # a patient's file, simulated
    with pytest.raises(InputFileError, match="made for another exercise file"):
        load_calibration(cal, None, "0" * 64)
    unbound = tmp_path / "unbound.json"
    save_force_model(unbound, model)
    with pytest.raises(InputFileError, match="does not say which exercise it was made for"):
        load_calibration(unbound, None, sha)
    simulated = tmp_path / "simulated.json"
    save_calibration(simulated, model, None, sha)  # rehab calibrate without --patient
    assert load_calibration(simulated, None, sha).n_components == model.n_components
    with pytest.raises(InputFileError, match="does not say which patient"):
        load_calibration(simulated, PATIENT, sha)  # not for a patient on the robot
    for blank in ("", "  "):
        with pytest.raises(ParameterError, match="expected a pseudonymous patient id"):
            save_calibration(simulated, model, blank, sha)


def test_registration_round_trip_and_owner(exercise_files):
    _, _, reg, _ = exercise_files
    r = load_registration(reg, PATIENT)
    assert r.limb_length_m == LIMB_M and r.arm == "right"
    frames.check_transform(r.T_base_body)
    with pytest.raises(InputFileError, match="not 'P99'"):
        load_registration(reg, "P99")


@pytest.mark.parametrize(
    ("change", "words"),
    [
        ({"calibration": None}, "no calibration for patient 'P07'"),
        ({"registration": None}, "no registration for patient 'P07'"),
        ({"patient_id": "P08"}, "made for patient"),
    ],
)
def test_refuses_before_connecting(exercise_files, change, words):
    c = FakeUrController()
    make, made = fake_factory(c)
    with pytest.raises(RehabError, match=words):
        run_robot_session(options(exercise_files, **change), make, ask=yes, say=lambda s: None)
    assert not made and not c.calls, "the robot was contacted although the files were refused"


# -- dry run, confirmation ----------------------------------------------------------------------


def test_dry_run_connects_plans_prints_and_never_moves(exercise_files):
    c = FakeUrController()
    make, _ = fake_factory(c)
    out: list[str] = []
    results = run_robot_session(
        options(exercise_files, dry_run=True), make, ask=yes, say=out.append
    )
    assert results == []
    text = "\n".join(out)
    assert "first commands (base frame, not sent)" in text and "dry run: nothing was sent" in text
    assert "speed factor 0.5 (first run)" in text
    names = c.names()
    assert "speedL" not in names and "zeroFtSensor" not in names and "setWatchdog" not in names
    assert "stopScript" in names and "control.disconnect" in names


def test_declining_the_confirmation_sends_nothing(exercise_files):
    c = FakeUrController()
    make, _ = fake_factory(c)
    answers = iter(["y", "y", "n"])  # unloaded: yes, attached: yes, start motion: NO
    results = run_robot_session(
        options(exercise_files), make, ask=lambda q: next(answers), say=lambda s: None
    )
    assert results == []
    assert "speedL" not in c.names() and "control.disconnect" in c.names()


def test_no_answer_at_the_prompt_is_a_no(exercise_files):
    c = FakeUrController()
    make, _ = fake_factory(c)

    def eof(_):
        raise EOFError

    assert run_robot_session(options(exercise_files), make, ask=eof, say=lambda s: None) == []
    assert "zeroFtSensor" not in c.names() and "speedL" not in c.names()


def test_start_offset_too_large_is_refused_without_motion(exercise_files):
    c = FakeUrController()
    c.position = c.position + np.array([0.0, 0.0, 0.10])  # 10 cm above the start
    make, _ = fake_factory(c)
    with pytest.raises(HardwareError, match=r"10\.0 cm from the exercise's start"):
        run_robot_session(options(exercise_files), make, ask=yes, say=lambda s: None)
    assert "speedL" not in c.names() and "control.disconnect" in c.names()


# -- motion ---------------------------------------------------------------------------------------


def test_a_first_run_completes_at_reduced_speed_and_stops(exercise_files):
    c = FakeUrController()
    make, made = fake_factory(c)
    out: list[str] = []
    results = run_robot_session(
        options(exercise_files), make, ask=yes, say=out.append, first_run=True
    )
    assert [r.outcome for r in results] == ["completed"], (results[-1].halt_reason, out[-3:])
    backend = made[0]
    assert backend.config.max_linear_speed == pytest.approx(0.125)
    sent = np.array([a[0] for n, a in c.calls if n == "speedL"])
    assert np.max(np.linalg.norm(sent[:, :3], axis=1)) <= 0.125 + 1e-12
    names = c.names()
    assert names.index("zeroFtSensor") < names.index("speedL")
    assert names.count("zeroFtSensor") == 2  # unloaded, then with the arm relaxed
    assert "speedStop" in names[names.index("speedL") :] and "stopScript" in names


def test_first_run_params_scale_pace_and_speed():
    from rehablfd.control.modes import passive
    from rehablfd.control.params import ControllerParams

    p = ControllerParams(mode=passive(0.8), tau=1.0)
    q = first_run_params(p, 0.5)
    assert q.mode.eps == pytest.approx(0.4) and q.kappa_max == pytest.approx(0.5)
    assert q.v_max == pytest.approx(0.125) and q.reverse_speed <= q.v_max


def test_ctrl_c_during_the_session_stops_and_disconnects(exercise_files):
    c = FakeUrController()
    n = [0]

    def interrupt(ctrl):
        n[0] += 1
        if ctrl.names().count("speedL") == 50:
            raise KeyboardInterrupt

    c.on_wait = interrupt
    make, _ = fake_factory(c)
    with pytest.raises(KeyboardInterrupt):
        run_robot_session(options(exercise_files), make, ask=yes, say=lambda s: None)
    names = c.names()
    last_speedl = len(names) - 1 - names[::-1].index("speedL")
    assert "speedStop" in names[last_speedl:], "Ctrl-C did not end in speedStop"
    assert "stopScript" in names[last_speedl:] and "control.disconnect" in names


def test_a_protective_stop_during_the_session_halts_it(exercise_files):
    c = FakeUrController()

    def protective_stop(ctrl):
        if ctrl.names().count("speedL") == 100:
            ctrl.safety_mode = 3

    c.on_wait = protective_stop
    make, _ = fake_factory(c)
    results = run_robot_session(options(exercise_files), make, ask=yes, say=lambda s: None)
    assert results[-1].outcome == "halted"
    names = c.names()
    assert names.count("speedL") == 100, "commands were sent after the protective stop"
    assert "speedStop" in names[names.index("speedL") :]


def test_a_60_n_push_halts_with_a_fast_stop(exercise_files):
    """The supervisor's HALT (|f| >= 50 N): a zero twist at the halt deceleration, then speedStop."""
    c = FakeUrController()

    def push(ctrl):
        if ctrl.names().count("speedL") == 100:
            ctrl.external_wrench = np.array([60.0, 0.0, 0.0, 0.0, 0.0, 0.0])

    c.on_wait = push
    make, _ = fake_factory(c)
    results = run_robot_session(options(exercise_files), make, ask=yes, say=lambda s: None)
    assert results[-1].outcome == "halted" and "50" in results[-1].halt_reason
    speedls = [a for n, a in c.calls if n == "speedL"]
    assert np.allclose(speedls[-1][0], 0.0) and speedls[-1][1] == pytest.approx(10.0)
    names = c.names()
    last = len(names) - 1 - names[::-1].index("speedL")
    assert "speedStop" in names[last:] and "stopScript" in names[last:]


@pytest.mark.parametrize(("drift_n_per_s", "expect"), [(0.3, "rezero"), (1.5, "fault")])
def test_drift_between_repetitions_re_zeroes_or_stops(exercise_files, drift_n_per_s, expect):
    """The F/T offset grows from the first motion on (the stand-in's drift_wrench): 0.3 N/s is
    still under 1 N after the ~2 s repetition, but its trend crosses 1 N within the 60 s horizon
    (re-zero); 1.5 N/s is past the 2 N deadband (stop)."""
    c = FakeUrController()
    t0 = []

    def drift(ctrl):
        if "speedL" in ctrl.names():
            if not t0:
                t0.append(ctrl.timestamp)
            ctrl.drift_wrench = np.array([drift_n_per_s * (ctrl.timestamp - t0[0]), 0, 0, 0, 0, 0])

    c.on_wait = drift
    make, _ = fake_factory(c)
    out: list[str] = []
    opt = options(exercise_files, repetitions=2)
    if expect == "fault":
        with pytest.raises(HardwareError, match="F/T drift"):
            run_robot_session(opt, make, ask=yes, say=out.append, first_run=False)
    else:
        results = run_robot_session(opt, make, ask=yes, say=out.append, first_run=False)
        assert [r.outcome for r in results] == ["completed", "completed"], out
        assert c.names().count("zeroFtSensor") == 3, "no re-zero between the repetitions"
        assert any("re-zeroed" in line for line in out)
    assert "stopScript" in c.names()


# -- the CLI ----------------------------------------------------------------------------------------


def _run_argv(ex, db, *, cal=None, reg=None, host=HOST, handle_mass="0.5"):
    """``rehab run EX --robot ur5e ...`` with the given files (None: the option left out)."""
    argv = ["run", str(ex), "--robot", "ur5e", "--patient", PATIENT, "--db", str(db)]
    for flag, value in (
        ("--host", host),
        ("--calibration", cal),
        ("--registration", reg),
        ("--handle-mass", handle_mass),
    ):
        if value is not None:
            argv += [flag, str(value)]
    return argv


def _patch_ur5e(monkeypatch, controller, *, scaled=True):
    """``rehab run --robot ur5e`` talks to ``controller`` (the ur_rtde stand-in) instead of a robot;
    ``scaled``: the first-run speed factor reaches its config, as on the robot."""

    def fake_backend(args, factor):
        cfg = UrConfig(host=args.host, stop_settle_s=0.02, handle_mass_kg=args.handle_mass)
        return UrRtdeBackend(
            cfg.scaled(factor) if scaled and factor < 1 else cfg,
            controller.control_factory,
            controller.receive_factory,
            clock=controller.clock,
            sleep=controller.sleep,
        )

    monkeypatch.setattr(cmd_run, "_ur5e_backend", fake_backend)


def test_cli_refuses_without_calibration(exercise_files, tmp_path, capsys):
    ex, _, reg, _ = exercise_files
    rc = main(_run_argv(ex, tmp_path / "db.sqlite3", reg=reg))
    assert rc == 1
    assert "no calibration for patient 'P07'" in capsys.readouterr().err
    assert not (tmp_path / "db.sqlite3").exists(), "the store was opened before the refusal"


def test_cli_dry_run_and_a_recorded_session(exercise_files, tmp_path, monkeypatch, capsys):
    ex, cal, reg, _ = exercise_files
    c = FakeUrController()
    _patch_ur5e(monkeypatch, c)
    db = tmp_path / "db.sqlite3"
    common = [*_run_argv(ex, db, cal=cal, reg=reg), "--alpha", "1.0"]
    assert main([*common, "--dry-run"]) == 0
    assert "speedL" not in c.names()
    assert c.payload == (0.5, [0.0, 0.0, 0.0])
    assert main([*common, "--yes", "--out", str(tmp_path / "out")]) == 0, capsys.readouterr().err
    assert (tmp_path / "out" / "run.json").exists() and (
        tmp_path / "out" / "repetition_1.csv"
    ).exists()
    with SessionStore.open(db) as store:
        rows = store.sessions(PATIENT)
    assert [(r.backend, r.outcome) for r in rows] == [("ur5e", "completed")]
    assert "(first run)" in capsys.readouterr().out
    # the second run of this patient on this exercise is no longer a first run
    main([*common, "--dry-run"])
    assert "(first run)" not in capsys.readouterr().out


def test_cli_sigterm_mid_session_stops_the_robot_and_records_the_abort(
    exercise_files, tmp_path, monkeypatch
):
    import os
    import signal

    ex, cal, reg, _ = exercise_files
    c = FakeUrController()

    def terminate(ctrl):
        if ctrl.names().count("speedL") == 50:
            os.kill(os.getpid(), signal.SIGTERM)

    c.on_wait = terminate
    _patch_ur5e(monkeypatch, c, scaled=False)
    db = tmp_path / "db.sqlite3"
    before = signal.getsignal(signal.SIGTERM)
    with pytest.raises(SystemExit, match="SIGTERM"):
        main([*_run_argv(ex, db, cal=cal, reg=reg), "--yes"])
    assert signal.getsignal(signal.SIGTERM) is before, "the SIGTERM handler was not restored"
    names = c.names()
    last = len(names) - 1 - names[::-1].index("speedL")
    assert "speedStop" in names[last:] and "stopScript" in names[last:]
    with SessionStore.open(db) as store:
        assert [r.outcome for r in store.sessions(PATIENT)] == ["aborted"]


def test_cli_ur5e_needs_host_and_handle_mass(exercise_files, tmp_path, capsys):
    ex, cal, reg, _ = exercise_files
    args = [
        *_run_argv(ex, tmp_path / "db.sqlite3", cal=cal, reg=reg, host=None, handle_mass=None),
        "--dry-run",
    ]
    assert main(args) == 1
    assert "--host" in capsys.readouterr().err
    assert main([*args, "--host", HOST]) == 1
    assert "--handle-mass" in capsys.readouterr().err


def test_prepare_reads_the_limb_length_from_the_registration(exercise_files):
    assert prepare(options(exercise_files)).limb_length_m == LIMB_M
    assert prepare(options(exercise_files, limb_length_m=0.6)).limb_length_m == 0.6
