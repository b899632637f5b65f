"""``--placement``: the option's values and the summary's record of where the robot stood."""

from __future__ import annotations

import numpy as np
import pytest

from rehablfd.errors import ParameterError
from rehablfd.experiments.placement import PLACEMENTS, check_placement, placement_summary

pytestmark = pytest.mark.sim


@pytest.mark.parametrize("bad", ["Auto", "", "grid", "fixed "])
def test_an_unknown_placement_is_refused_in_one_line(bad: str) -> None:
    with pytest.raises(ParameterError, match="placement: expected one of fixed, auto") as err:
        check_placement(bad)
    assert "\n" not in str(err.value)


def test_the_known_placements_pass() -> None:
    assert [check_placement(p) for p in PLACEMENTS] == ["fixed", "auto"]


def test_the_summary_records_the_base_relative_to_the_seat() -> None:
    from rehablfd.backends.factory import sim_world

    fixed = sim_world(0.57)
    rec = placement_summary(fixed, "fixed")
    assert rec["robot_base_from_seat_m"] == pytest.approx(
        [0.6, 0.6, 0.15], abs=1e-4
    )  # SimConfig's default
    assert "placement_margin_mm" not in rec
    moved = sim_world(0.57, base_position=(0.65, 0.3, 0.85), base_yaw_deg=30.0)
    rec = placement_summary(moved, "auto", chosen=type("C", (), {"margin_m": 0.0576})())
    assert rec["robot_base_from_seat_m"] == pytest.approx([0.65, 0.3, 0.3], abs=1e-4)
    assert rec["robot_base_yaw_deg"] == pytest.approx(30.0, abs=1e-2)
    assert rec["placement_margin_mm"] == pytest.approx(57.6)
    np.testing.assert_allclose(
        moved.T_world_body, fixed.T_world_body, atol=1e-9
    )  # the patient stays


def test_an_auto_session_runs_from_the_chosen_base_and_records_it(elbow):
    from rehablfd.experiments.session import simulate_session
    from rehablfd.sim import reach

    s = simulate_session(
        elbow, mode="passive", limb_length=0.55, placement="auto", alpha=1.0, k_restore=5.0
    )
    sm = s.summary
    assert sm["outcome"] == "completed"
    assert sm["placement"] == "auto" and sm["placement_margin_mm"] >= 1e3 * reach.MIN_MARGIN_M
    off = np.asarray(sm["robot_base_from_seat_m"])
    assert np.hypot(off[0], off[1]) >= reach.MIN_TRUNK_CLEARANCE_M
    assert not np.allclose(off, [0.6, 0.6, 0.15], atol=1e-3)  # a base other than the fixed one


def test_an_unknown_placement_stops_a_session_before_any_world(elbow):
    from rehablfd.experiments.session import simulate_session

    with pytest.raises(ParameterError, match="placement: expected"):
        simulate_session(elbow, mode="passive", limb_length=0.55, placement="near")


@pytest.mark.parametrize("command", ["simulate", "calibrate"])
def test_the_cli_takes_fixed_or_auto_only(command, tmp_path, capsys):
    from rehablfd.cli.main import build_parser

    parser = build_parser()
    base = [command, str(tmp_path / "ex.json"), "--out", str(tmp_path / "out")]
    assert parser.parse_args(base).placement == "fixed"  # the default: every existing figure stands
    assert parser.parse_args([*base, "--placement", "auto"]).placement == "auto"
    with pytest.raises(SystemExit) as exc:
        parser.parse_args([*base, "--placement", "nearest"])
    assert exc.value.code == 2 and "invalid choice: 'nearest'" in capsys.readouterr().err
