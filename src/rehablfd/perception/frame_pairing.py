"""Pairing of colour and depth frames that arrive as two separate time-ordered streams."""

from __future__ import annotations

from collections import deque
from collections.abc import Iterator
from typing import Any


class FramePairer:
    """Pair colour frames with the depth frame nearest in time (each stream arrives in time order,
    the two streams interleaved in any way).

    A colour frame is paired once a depth frame at or after its time has arrived (or the streams
    ended): its partner is the nearer of the last depth before it and the first at or after it, if
    within ``tolerance`` [s]; otherwise it is dropped (counted in ``dropped``). A depth frame may
    serve two colour frames.
    """

    def __init__(self, tolerance: float) -> None:
        self.tolerance = tolerance
        self.colors: deque[tuple[float, Any]] = deque()
        self.depths: deque[tuple[float, Any]] = deque()
        self.dropped = 0

    def add_color(self, t: float, image: Any) -> None:
        self.colors.append((t, image))

    def add_depth(self, t: float, image: Any) -> None:
        self.depths.append((t, image))

    def pairs(self, final: bool = False) -> Iterator[tuple[float, Any, Any]]:
        """(colour time [s], colour, depth) for every colour frame that can be decided now."""
        while self.colors:
            tc, color = self.colors[0]
            later = next((i for i, (td, _) in enumerate(self.depths) if td >= tc), None)
            if later is None and not final:
                return
            cands = [
                i
                for i in ((len(self.depths) if later is None else later) - 1, later)
                if i is not None and 0 <= i < len(self.depths)
            ]
            best = min(cands, key=lambda i: abs(self.depths[i][0] - tc), default=None)
            self.colors.popleft()
            if best is None or abs(self.depths[best][0] - tc) > self.tolerance:
                self.dropped += 1
                continue
            for _ in range(best):
                self.depths.popleft()
            yield tc, color, self.depths[0][1]
