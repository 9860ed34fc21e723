"""A campaign's results on disk: ``DIR/runs.csv`` and ``DIR/runs/<run>/{metrics.json,row.json}``.

Each finished run is written at once: its ``metrics.json`` and ``row.json`` atomically (temporary
file, fsync, rename), then its row appended to ``runs.csv`` and fsynced (the whole file is
rewritten atomically instead when the row brings a new column). ``row.json`` is the record: a
client killed with SIGKILL between the two writes loses nothing, ``load`` rebuilds ``runs.csv``
from the ``row.json`` files. At the end ``runs.csv`` is rewritten in grid order, so its content
never depends on the order in which runs finished.
"""
from __future__ import annotations

import csv
import io
import json
import math
import os
import subprocess
from pathlib import Path

import numpy as np

from quad_psmc.analysis.metrics import flatten

KEY_COLUMNS = ('scenario', 'mode', 'gain_set', 'seed', 'overrides')
STATUS_COLUMNS = ('status', 'reason', 'diverged_at_s', 'wall_s', 'engine', 'code_revision')
#: statuses whose rows are results (a resumed campaign never recomputes them); ``fault`` rows
#: are run again by --resume
DONE = ('finished', 'diverged')
#: metrics.json entries that are not metrics of the run (or are in the key/status columns)
_NOT_METRICS = {'bag', 'scenario', 'mode', 'seed', 'gain_set', 'skipped', 'run_status', 'modes_seen'}
#: columns that measure the machine rather than the run (excluded when rows are compared)
MACHINE_COLUMNS_PREFIX = ('wall_s', 'compute_time_ms.', 'wall_time_s', 'speed_x_realtime', 'startup_s',
                          'first_step_unix_s', 'sched_priority')


def code_revision(root: Path) -> str:
    """``git rev-parse --short=12 HEAD`` of ``root`` (``+dirty`` with uncommitted changes to
    tracked files), or ``unknown`` outside a git checkout."""
    try:
        rev = subprocess.run(['git', '-C', str(root), 'rev-parse', '--short=12', 'HEAD'], capture_output=True,
                             text=True, timeout=10).stdout.strip()
        if not rev:
            return 'unknown'
        dirty = subprocess.run(['git', '-C', str(root), 'status', '--porcelain'],
                               capture_output=True, text=True, timeout=10).stdout.strip()
        return rev + ('+dirty' if dirty else '')
    except (OSError, subprocess.SubprocessError):
        return 'unknown'


def _json_default(o):
    if isinstance(o, np.integer):
        return int(o)
    if isinstance(o, np.floating):
        return float(o)
    if isinstance(o, Path):
        return str(o)
    raise TypeError(type(o).__name__)


def atomic_write(path: Path, text: str) -> None:
    tmp = path.with_name(f'.{path.name}.{os.getpid()}.tmp')
    with open(tmp, 'w') as f:
        f.write(text)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)
    _fsync_dir(path.parent)


def _fsync_dir(d: Path) -> None:
    try:
        fd = os.open(d, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def make_row(spec, result: dict, engine: str, revision: str) -> dict:
    """One runs.csv row: key, status, every scalar metric (flattened), wall time, revision."""
    row = {'scenario': spec.scenario, 'mode': spec.mode, 'gain_set': spec.gain_set, 'seed': int(spec.seed),
           'overrides': spec.overrides, 'status': result['status'], 'reason': result.get('reason') or '',
           'diverged_at_s': result.get('diverged_at_s'), 'wall_s': round(float(result.get('wall_s', math.nan)), 3),
           'engine': engine, 'code_revision': revision}
    metrics = {k: v for k, v in (result.get('metrics') or {}).items() if k not in _NOT_METRICS}
    for k, v in flatten(metrics).items():
        row[k] = float(v) if isinstance(v, np.floating) else int(v) if isinstance(v, np.integer) else v
    return row


def row_key(row: dict) -> tuple:
    return (row['scenario'], row['mode'], row['gain_set'], int(row['seed']))


def run_id(row: dict) -> str:
    return f"{row['scenario']}-{row['mode']}-{row['gain_set']}-{row['seed']}"


def _cell(v):
    if v is None:
        return ''
    if isinstance(v, bool):
        return 'true' if v else 'false'
    return v


class ResultsTable:
    def __init__(self, out: Path):
        self.out = Path(out)
        self.runs_dir = self.out / 'runs'
        self.csv_path = self.out / 'runs.csv'
        self.rows: dict[tuple, dict] = {}
        self.columns: list[str] = list(KEY_COLUMNS + STATUS_COLUMNS)

    def exists(self) -> bool:
        return self.csv_path.exists() or (self.runs_dir.is_dir() and any(self.runs_dir.glob('*/row.json')))

    def load(self) -> dict[tuple, dict]:
        """Every recorded row (from ``runs/*/row.json``); ``runs.csv`` is rebuilt from them."""
        self.rows = {}
        for f in sorted(self.runs_dir.glob('*/row.json')):
            try:
                row = json.loads(f.read_text())
            except (OSError, ValueError):
                continue   # never completed: the run is done again
            self.rows[row_key(row)] = row
        self.rewrite()
        return self.rows

    def recorded_result(self, spec, revision: str) -> dict | None:
        """A finished or diverged run of an earlier session as a task result (status, reason,
        metrics, ...), read back from its folder; None when it is not there in full or was
        computed by another code revision than ``revision`` (its copy would be labelled wrong)."""
        d = self.runs_dir / spec.run_id
        try:
            row = json.loads((d / 'row.json').read_text())
            metrics = json.loads((d / 'metrics.json').read_text())
        except (OSError, ValueError):
            return None
        if row.get('status') not in DONE or row.get('code_revision') != revision or revision == 'unknown':
            return None
        metrics.pop('campaign', None)
        return {'status': row['status'], 'reason': row.get('reason') or '', 'diverged_at_s': row.get('diverged_at_s'),
                'metrics': metrics, 'wall_s': row.get('wall_s')}

    def record(self, row: dict, metrics: dict | None) -> None:
        d = self.runs_dir / run_id(row)
        d.mkdir(parents=True, exist_ok=True)
        if metrics:
            atomic_write(d / 'metrics.json', json.dumps(metrics, indent=2, default=_json_default) + '\n')
        atomic_write(d / 'row.json', json.dumps(row, default=_json_default) + '\n')
        replaced = row_key(row) in self.rows
        self.rows[row_key(row)] = row
        if replaced or any(k not in self.columns for k in row) or not self.csv_path.exists():
            self.rewrite()
        else:
            self._append(row)

    def _append(self, row: dict) -> None:
        buf = io.StringIO()
        csv.DictWriter(buf, fieldnames=self.columns, lineterminator='\n').writerow(
            {k: _cell(row.get(k)) for k in self.columns})
        with open(self.csv_path, 'a') as f:
            f.write(buf.getvalue())
            f.flush()
            os.fsync(f.fileno())

    def rewrite(self, order: list[tuple] | None = None) -> None:
        """Atomically rewrite runs.csv (rows in ``order`` first, then the rest sorted)."""
        keys = list(self.rows)
        if order is not None:
            rank = {k: i for i, k in enumerate(order)}
            keys.sort(key=lambda k: (rank.get(k, len(rank)), k))
        rows = [self.rows[k] for k in keys]
        cols = list(KEY_COLUMNS + STATUS_COLUMNS)
        cols += [c for c in dict.fromkeys(c for r in rows for c in r) if c not in cols]
        self.columns = cols
        buf = io.StringIO()
        w = csv.DictWriter(buf, fieldnames=cols, lineterminator='\n')
        w.writeheader()
        for r in rows:
            w.writerow({k: _cell(r.get(k)) for k in cols})
        self.out.mkdir(parents=True, exist_ok=True)
        atomic_write(self.csv_path, buf.getvalue())


def read_csv(path: Path) -> list[dict]:
    """runs.csv back as dicts (numbers as float where they parse)."""
    with open(path, newline='') as f:
        rows = list(csv.DictReader(f))
    for r in rows:
        for k, v in r.items():
            if k in KEY_COLUMNS[:3] or k in ('status', 'reason', 'engine', 'code_revision', 'overrides'):
                continue
            try:
                r[k] = float(v) if v != '' else None
            except (TypeError, ValueError):
                pass
    return rows
