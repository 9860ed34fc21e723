"""Bisection for one axis, one direction, one controller. Pure.

The probes lie on a grid of ``2**depth`` equal steps from the nominal value to the range's end.
The end is probed first: if the controller survives there (observed survival >= 1/2), the search
stops (the boundary is beyond the range). Otherwise ``depth`` bisection steps find the grid cell
where survival crosses 1/2, so a search flies at most ``depth + 1`` probes and brackets the
boundary to ``|end - nominal| / 2**depth``. On a whole-number axis (the command delay) the grid is
rounded to whole numbers; a value met twice is flown once. The search is a pure function of the survival recorded
so far, so a resumed envelope walks the same probes again and finds them recorded.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from collections.abc import Callable

from quad_psmc.envelope.axes import AXES, round_sig

#: what ``survival(value)`` returns for a probe not flown yet
NOT_FLOWN = None


@dataclass(frozen=True)
class Search:
    axis: str
    start: float      # the nominal value
    end: float        # LO or HI of the range
    depth: int

    @property
    def direction(self) -> str:
        return '+' if self.end > self.start else '-'

    def grid(self) -> list[float]:
        """The grid values 1 .. 2**depth (the nominal value, grid 0, is not part of it)."""
        n = 2 ** self.depth
        snap = AXES[self.axis].snap if self.axis in AXES else round_sig
        return [snap(self.start + (self.end - self.start) * k / n) for k in range(1, n + 1)]

    def walk(self, survival: Callable[[float], float | None]) -> tuple[list[float], float | None]:
        """(the probes visited so far, the next one to fly or None when the search is over).
        ``survival(value)``: the observed survival fraction, None when not flown yet, NaN when
        every run of the probe was a fault (the search stops there)."""
        grid = self.grid()
        visited = []
        lo, hi = -1, len(grid) - 1          # indices into grid: lo survives (-1: nominal), hi fails
        k = hi
        while True:
            value = grid[k]
            f = survival(value)
            if f is NOT_FLOWN:
                return visited, value
            visited.append(value)
            if math.isnan(f):
                return visited, None
            if k == len(grid) - 1 and f >= 0.5:
                return visited, None        # survives at the end of the range
            if f >= 0.5:
                lo = k
            else:
                hi = k
            if hi - lo <= 1:
                return visited, None
            k = (lo + hi) // 2

    def max_probes(self) -> int:
        return self.depth + 1
