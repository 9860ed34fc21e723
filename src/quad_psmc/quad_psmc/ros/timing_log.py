"""Per-step wall-clock timings of a node, for diagnosing real-time deadline misses.

With ``QUAD_PSMC_TIMING_DIR`` set, the plant and the controller note per step the
``time.monotonic()`` of each event on their side of the loop (CLOCK_MONOTONIC is one clock for
every process on a Linux machine, so the two files line up) and write ``DIR/<node>.timing.csv``
when they close. Off (the default) it costs one attribute test per step. ``tools/benchmark.py
--realtime`` sets it and ``quad_psmc.analysis.deadlines`` reads the two files.
"""
from __future__ import annotations

import csv
import gc
import os
import time
from pathlib import Path

ENV = 'QUAD_PSMC_TIMING_DIR'


class TimingLog:
    """Rows of floats in memory, one CSV at close (nothing is written during the run)."""

    def __init__(self, node: str, columns: tuple[str, ...], directory: str | None = None):
        directory = directory if directory is not None else os.environ.get(ENV)
        self.path = Path(directory) / f'{node}.timing.csv' if directory else None
        self.columns = columns
        self.rows: list[tuple] = []

    @property
    def on(self) -> bool:
        return self.path is not None

    def add(self, *row) -> None:
        self.rows.append(row)

    def close(self) -> None:
        if self.path is None:
            return
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            with open(self.path, 'w', newline='') as f:
                w = csv.writer(f)
                w.writerow(self.columns)
                w.writerows(self.rows)
        except OSError:   # diagnostics only: a full disk must not turn a run into a fault
            pass
        self.path = None


class GcLog(TimingLog):
    """The interpreter's garbage collections (generation, start, end, objects collected), from
    ``gc.callbacks``: a collection of the oldest generation can take milliseconds."""

    def __init__(self, node: str, directory: str | None = None):
        super().__init__(f'{node}-gc', ('generation', 'start', 'end', 'collected'), directory)
        self._gc, self._t0 = gc, None
        if self.on:
            gc.callbacks.append(self._on_gc)

    def _on_gc(self, phase, info):
        if phase == 'start':
            self._t0 = time.monotonic()
        elif self._t0 is not None:
            self.add(info['generation'], self._t0, time.monotonic(), info['collected'])
            self._t0 = None

    def close(self) -> None:
        if self._on_gc in self._gc.callbacks:
            self._gc.callbacks.remove(self._on_gc)
        super().close()
