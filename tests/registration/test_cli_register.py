"""``rehab register --robot sim`` writes a registration that ``rehab run`` can load."""

from __future__ import annotations

import pytest

from rehablfd.cli.main import main
from rehablfd.robot_session import load_registration


@pytest.mark.slow
def test_register_sim_writes_the_registration(tmp_path, capsys) -> None:  # type: ignore[no-untyped-def]
    out = tmp_path / "reg.json"
    assert main(["register", "--robot", "sim", "--patient", "p07", "--out", str(out), "--limb-length", "0.55",
                 "--trunk-yaw-deg", "10"]) == 0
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
