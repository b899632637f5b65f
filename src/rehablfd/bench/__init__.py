"""Benchmarks: figures measured in one run, next to a peer library run in the same process.

Each suite is a module ``rehablfd.bench.<name>`` exposing ``run(quick: bool = False) -> dict``
returning a flat JSON-serialisable dict of figures. Benchmarks are not tests: nothing here
asserts a time.
"""

SUITES: tuple[str, ...] = ("learning", "control", "sim", "perception", "robot")
