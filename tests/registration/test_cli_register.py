"""``rehab register --robot sim`` writes a registration that ``rehab run`` can load."""

from __future__ import annotations

import pytest

from rehablfd.cli.main import main
from rehablfd.session.files import load_registration


@pytest.mark.slow
def test_register_sim_writes_the_registration(tmp_path, capsys) -> None:  # type: ignore[no-untyped-def]
    out = tmp_path / "reg.json"
    assert (
        main(
            [
                "register",
                "--robot",
                "sim",
                "--patient",
                "p07",
                "--out",
                str(out),
                "--limb-length",
                "0.55",
                "--trunk-yaw-deg",
                "10",
            ]
        )
        == 0
    )
    text = capsys.readouterr().out
    assert "registered from 4 view(s)" in text and "registration_origin_error_m" in text
    reg = load_registration(out, "p07")
    assert reg.limb_length_m == pytest.approx(0.55, abs=0.02) and reg.arm == "right"


def test_register_needs_patient_and_out(capsys) -> None:  # type: ignore[no-untyped-def]
    assert main(["register", "--robot", "sim"]) == 1
    assert "--patient is required" in capsys.readouterr().err


def test_register_ur5e_needs_host(capsys) -> None:  # type: ignore[no-untyped-def]
    assert main(["register", "--robot", "ur5e", "--patient", "p", "--out", "x.json"]) == 1
    assert "--host is required" in capsys.readouterr().err


def test_register_ur5e_checks_the_hand_eye_file_before_the_robot(tmp_path, capsys) -> None:  # type: ignore[no-untyped-def]
    argv = [
        "register",
        "--robot",
        "ur5e",
        "--host",
        "127.0.0.1",
        "--hand-eye",
        str(tmp_path / "none.json"),
        "--patient",
        "p",
        "--out",
        str(tmp_path / "r.json"),
    ]
    assert main(argv) == 1
    assert "none.json: cannot read" in capsys.readouterr().err


def test_register_ur5e_names_an_unreachable_controller(tmp_path, capsys) -> None:  # type: ignore[no-untyped-def]
    from rehablfd.registration.handeye import save_hand_eye
    from rehablfd.sim.cameras.wrist.register import calibrate_sim_hand_eye

    he = tmp_path / "he.json"
    save_hand_eye(he, calibrate_sim_hand_eye(None))
    argv = [
        "register",
        "--robot",
        "ur5e",
        "--host",
        "127.0.0.1",
        "--hand-eye",
        str(he),
        "--patient",
        "p",
        "--out",
        str(tmp_path / "r.json"),
    ]
    assert main(argv) == 1
    assert "cannot reach the UR controller at 127.0.0.1:30004" in capsys.readouterr().err
