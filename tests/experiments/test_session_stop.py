"""``simulate_session(should_stop=...)``: the operator's stop (the web app's STOP button) ends the
session through the runtime's stop path and skips the remaining repetitions."""

from __future__ import annotations

from rehablfd.experiments.session import simulate_session
from rehablfd.runtime import OPERATOR_STOP

from .conftest import FAST

#: the stop comes after this many polls (one per 2 ms control step)
STOP_AFTER_STEPS = 200


def test_a_stop_mid_session_aborts_it_and_skips_the_other_repetitions(elbow) -> None:
    polls = [0]

    def should_stop() -> bool:
        polls[0] += 1
        return polls[0] >= STOP_AFTER_STEPS

    s = simulate_session(
        elbow, mode="passive", limb_length=0.55, repetitions=2, should_stop=should_stop, **FAST
    )
    assert s.result.outcome == "aborted" and s.result.halt_reason == OPERATOR_STOP
    assert len(s.repetition_results) == 1  # the second repetition never started
    assert s.result.steps == STOP_AFTER_STEPS  # stopped at the step the poll said so
    assert s.summary["progress_final"] < 0.5
