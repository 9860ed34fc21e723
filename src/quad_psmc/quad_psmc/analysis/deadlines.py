"""Where a real-time step's 10 ms went: the timing logs of the plant and the controller, joined.

    python -m quad_psmc.analysis.deadlines DIR [--dt 0.01] [--show 10]

``DIR`` holds the files a run writes with ``QUAD_PSMC_TIMING_DIR=DIR`` (ros/timing_log.py):
``plant.timing.csv`` (step, state published, deadline, missed), ``plant-cmd.timing.csv`` (every
command's arrival), ``controller.timing.csv`` (each input's arrival, the law's start and end, the
command's publication) and the garbage collections of both processes. Every time is one
CLOCK_MONOTONIC, so a step splits into segments that add up to the command's arrival:

    plant_late   the state went out after its period began (the plant was busy or descheduled)
    state_in     plant publish -> the controller has pose and twist
    preview_wait ... -> the controller also has the reference preview
    queued       ... -> the law starts (the controller was busy with something else)
    compute      the law (ControlStep: the solver and its Python around it)
    cmd_out      the command published -> its arrival in the plant

A missed step is put down to the segment that exceeded its own median by the most; a garbage
collection in either process that overlaps the step is named beside it. No ROS import: the
files are plain CSV.
"""
from __future__ import annotations

import argparse
import csv
import math
import sys
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

SEGMENTS = ('plant_late', 'state_in', 'preview_wait', 'queued', 'compute', 'cmd_out')


class TimingError(ValueError):
    """A timing folder that cannot be read (missing file, bad row)."""


def _read(path: Path) -> dict[str, np.ndarray]:
    if not path.exists():
        raise TimingError(f'{path} not found (was the run made with QUAD_PSMC_TIMING_DIR set?)')
    with open(path, newline='') as f:
        rows = list(csv.reader(f))
    if not rows:
        raise TimingError(f'{path} is empty')
    head, body = rows[0], rows[1:]
    try:
        cols = np.array([[float(v) if v != '' else math.nan for v in r] for r in body], dtype=float)
    except ValueError as exc:
        raise TimingError(f'{path}: {exc}') from None
    if cols.size == 0:
        cols = np.zeros((0, len(head)))
    if cols.shape[1] != len(head):
        raise TimingError(f'{path}: rows of {cols.shape[1]} values under {len(head)} columns')
    return {h: cols[:, i] for i, h in enumerate(head)}


@dataclass
class DeadlineReport:
    steps: int
    missed: int
    segments_ms: dict[str, np.ndarray]          # per step (nan where a part is missing)
    miss_steps: np.ndarray
    miss_rows: np.ndarray                       # their rows in segments_ms
    miss_cause: list[str]
    miss_gc: list[str]
    gc: dict[str, np.ndarray] = field(default_factory=dict)   # process -> pause durations (ms)

    def causes(self) -> dict[str, int]:
        out: dict[str, int] = {}
        for c in self.miss_cause:
            out[c] = out.get(c, 0) + 1
        return dict(sorted(out.items(), key=lambda kv: -kv[1]))


def _gc_overlaps(gc: dict[str, np.ndarray] | None, t0: np.ndarray, t1: np.ndarray) -> list[float]:
    """Per window [t0, t1]: milliseconds of collection inside it (0 without a GC log)."""
    if gc is None or gc['start'].size == 0:
        return [0.0] * len(t0)
    s, e = gc['start'], gc['end']
    return [float(np.clip(np.minimum(e, b) - np.maximum(s, a), 0, None).sum() * 1e3) for a, b in zip(t0, t1)]


def deadline_report(folder: Path, dt: float = 0.01) -> DeadlineReport:
    folder = Path(folder)
    plant = _read(folder / 'plant.timing.csv')
    cmds = _read(folder / 'plant-cmd.timing.csv')
    ctrl = _read(folder / 'controller.timing.csv')
    gcs = {p: _read(folder / f'{p}-gc.timing.csv') for p in ('plant', 'controller')
           if (folder / f'{p}-gc.timing.csv').exists()}
    dt_ns = int(round(dt * 1e9))
    steps = plant['step'].astype(int)
    n = len(steps)
    index = {int(k): i for i, k in enumerate(steps)}

    def by_step(stamps: np.ndarray, values: np.ndarray) -> np.ndarray:
        """Per plant step, the value of the first row stamped with it (nan if none)."""
        out = np.full(n, np.nan)
        for s, v in zip(stamps, values):
            i = index.get(int(round(s / dt_ns)))
            if i is not None and math.isnan(out[i]):
                out[i] = v
        return out

    arrived = by_step(cmds['stamp_ns'], cmds['arrived'])     # the first copy of each command
    c = {k: by_step(ctrl['stamp_ns'], ctrl[k]) for k in ('pose_rx', 'twist_rx', 'preview_rx', 'start', 'computed',
                                                          'published')}
    pub, deadline = plant['published'], plant['deadline']
    period_start = deadline - dt
    state = np.fmax(c['pose_rx'], c['twist_rx'])
    inputs = np.fmax(state, c['preview_rx'])
    seg = {'plant_late': np.clip(pub - period_start, 0, None),
           'state_in': state - pub,
           'preview_wait': np.clip(inputs - state, 0, None),
           'queued': c['start'] - inputs,
           'compute': c['computed'] - c['start'],
           'cmd_out': arrived - c['published']}
    seg_ms = {k: v * 1e3 for k, v in seg.items()}
    missed_mask = plant['missed'] > 0
    miss_idx = np.flatnonzero(missed_mask)
    med = {k: float(np.nanmedian(v)) if np.isfinite(v).any() else 0.0 for k, v in seg_ms.items()}
    causes, gc_notes = [], []
    windows_end = np.where(np.isfinite(arrived), np.fmax(arrived, deadline), deadline)
    overlaps = {p: _gc_overlaps(g, period_start[miss_idx], windows_end[miss_idx]) for p, g in gcs.items()}
    for j, i in enumerate(miss_idx):
        excess = {k: seg_ms[k][i] - med[k] for k in SEGMENTS if np.isfinite(seg_ms[k][i])}
        if not np.isfinite(c['start'][i]):
            causes.append('never computed' if np.isfinite(state[i]) else 'state never arrived')
        elif not np.isfinite(arrived[i]):
            causes.append('command never arrived')
        else:
            causes.append(max(excess, key=excess.get))
        notes = [f'{p} GC {overlaps[p][j]:.1f} ms' for p in overlaps if overlaps[p][j] > 0.05]
        gc_notes.append(', '.join(notes))
    gc_ms = {p: (g['end'] - g['start']) * 1e3 for p, g in gcs.items()}
    return DeadlineReport(n, int(missed_mask.sum()), seg_ms, steps[miss_idx], miss_idx, causes, gc_notes, gc_ms)


def _pct(v: np.ndarray, q: float) -> float:
    v = v[np.isfinite(v)]
    return float(np.percentile(v, q)) if v.size else math.nan


def format_report(r: DeadlineReport, show: int = 10) -> str:
    lines = [f'{r.steps} steps, {r.missed} deadline misses',
             f'{"segment (ms)":14s} {"p50":>7s} {"p99":>7s} {"max":>7s}'
             + (f' {"in misses (median)":>19s}' if r.missed else '')]
    for k in SEGMENTS:
        v = r.segments_ms[k]
        row = f'{k:14s} {_pct(v, 50):7.3f} {_pct(v, 99):7.3f} {np.nanmax(v) if np.isfinite(v).any() else math.nan:7.3f}'
        if r.missed:
            row += f' {_pct(v[r.miss_rows], 50):19.3f}'
        lines.append(row)
    for p, g in r.gc.items():
        lines.append(f'{p} garbage collections: {g.size}, longest {g.max() if g.size else 0:.2f} ms, '
                     f'{(g > 1.0).sum()} over 1 ms')
    if r.missed:
        lines.append('misses by cause: ' + ', '.join(f'{c} {n}' for c, n in r.causes().items()))
        with_gc = sum(1 for g in r.miss_gc if g)
        lines.append(f'misses with a garbage collection in the step: {with_gc} of {r.missed}')
        lines.append(f'first {min(show, r.missed)} misses (ms: ' + ', '.join(SEGMENTS) + '):')
        for j, (s, i) in enumerate(zip(r.miss_steps[:show], r.miss_rows)):
            vals = ' '.join(f'{r.segments_ms[k][i]:6.2f}' for k in SEGMENTS)
            lines.append(f'  step {int(s):5d}: {vals}  -> {r.miss_cause[j]}'
                         + (f' ({r.miss_gc[j]})' if r.miss_gc[j] else ''))
    return '\n'.join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog='deadlines', description=__doc__.split('\n')[0])
    ap.add_argument('folder', type=Path, help='the QUAD_PSMC_TIMING_DIR of a run')
    ap.add_argument('--dt', type=float, default=0.01, help='control period (s), default 0.01')
    ap.add_argument('--show', type=int, default=10, help='misses listed one by one (default 10)')
    args = ap.parse_args(argv)
    try:
        print(format_report(deadline_report(args.folder, args.dt), args.show))
    except TimingError as exc:
        print(f'deadlines: error: {exc}', file=sys.stderr)
        return 2
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
