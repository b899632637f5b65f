"""The time each control step integrates, from the robot's clock."""

from __future__ import annotations

#: one step integrates at most this many periods (one late package does not make the phase jump;
#: the staleness check halts on longer gaps), and at least this many (the controller needs dt > 0)
MAX_STEP_PERIODS = 5.0
MIN_STEP_PERIODS = 0.25


class StepClock:
    """The time [s] each control step integrates: the robot clock's advance (stamp differences).

    A real robot moves for the wall-clock time between two ``speedL`` commands, not for the
    nominal period: a loop that runs slower than 500 Hz and integrates the phase with the nominal
    2 ms lets the arm run ahead of its reference by the ratio (docs/robot.md, "What the real
    client showed", 1). Rules, per reading:

    * a stamp within 1 % of one period after the previous one (a simulation, a punctual robot):
      exactly ``period``, so fixed-step backends are bit-identical;
    * a repeated stamp (no new data): ``period``, owed back from the next advance, so that the
      controller's clock still runs ahead of a frozen stamp and the staleness check trips;
    * otherwise the advance less what is owed, clipped to ``[MIN_STEP_PERIODS, MAX_STEP_PERIODS]``
      periods (time credited below the advance is owed too);
    * a stamp that is not a number: ``period``.
    """

    def __init__(self, first_stamp: float, period: float) -> None:
        self.period = float(period)
        self.previous = float(first_stamp) - self.period
        self.owed = 0.0

    def dt(self, stamp: float) -> float:
        period = self.period
        delta = float(stamp) - self.previous
        if delta - delta != 0.0:  # NaN or inf
            return period
        self.previous = float(stamp)
        if delta <= 0.0:
            self.owed += period
            return period
        if self.owed == 0.0 and abs(delta - period) <= 0.01 * period:
            return period
        target = delta - self.owed
        dt = min(max(target, MIN_STEP_PERIODS * period), MAX_STEP_PERIODS * period)
        self.owed = max(0.0, dt - target)
        return dt
