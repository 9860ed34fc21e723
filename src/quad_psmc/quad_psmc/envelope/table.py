"""``DIR/envelope.csv``: one row per run, the probe's axis values beside the campaign row's key
columns, the outcome under the failure rule and the metrics the summary reads. Pure (files only).

Rows are appended (and fsynced) the moment a run is recorded; at the end of each round the file
is rewritten atomically in probe order. The campaign engine's own records (``DIR/runs.csv``,
``DIR/runs/<run>/row.json``) stay the reference: ``rebuild`` writes envelope.csv again from them.
"""
from __future__ import annotations

import csv
import io
import math
import os
from pathlib import Path

from quad_psmc.campaign.results import atomic_write
from quad_psmc.envelope.failure import CMD_COLUMN, FailureRule

CSV_NAME = 'envelope.csv'
HEAD = ('probe', 'kind', 'sobol', 'mode', 'gain_set', 'seed')
TAIL = ('status', 'outcome', 'failed', 'cmd_outside_eq28', 'prmse_cm', 'max_position_error_m', 'diverged_at_s',
        CMD_COLUMN, 'rescues', 'fallbacks', 'safe_holds', 'reason', 'wall_s', 'code_revision')


def columns(axes) -> list[str]:
    return list(HEAD) + [f'x.{a.name}' for a in axes] + list(TAIL)


def _flag(v) -> str:
    return '' if v is None else str(int(bool(v)))


def envelope_row(row: dict, probe, axes, rule: FailureRule) -> dict:
    """The envelope.csv row of one campaign row ``row`` of ``probe``."""
    values = dict(probe.values)
    out = {'probe': row['scenario'], 'kind': probe.kind, 'sobol': probe.tag, 'mode': row['mode'],
           'gain_set': row['gain_set'], 'seed': int(row['seed'])}
    for a in axes:
        out[f'x.{a.name}'] = values.get(a.name, a.nominal)
    out.update({k: row.get(k, '') for k in TAIL})
    out['outcome'] = rule.outcome(row)
    out['failed'] = _flag(rule.failed(row))
    out['cmd_outside_eq28'] = _flag(rule.cmd_outside(row))
    return out


def _cell(v):
    if v is None:
        return ''
    if isinstance(v, float) and not math.isfinite(v):
        return str(v)
    return v


class EnvelopeTable:
    def __init__(self, out: Path, axes):
        self.path = Path(out) / CSV_NAME
        self.cols = columns(axes)

    def _text(self, rows, header: bool) -> str:
        buf = io.StringIO()
        w = csv.DictWriter(buf, fieldnames=self.cols, lineterminator='\n', extrasaction='ignore')
        if header:
            w.writeheader()
        for r in rows:
            w.writerow({k: _cell(r.get(k)) for k in self.cols})
        return buf.getvalue()

    def append(self, row: dict) -> None:
        new = not self.path.exists()
        with open(self.path, 'a') as f:
            f.write(self._text([row], header=new))
            f.flush()
            os.fsync(f.fileno())

    def rewrite(self, rows) -> None:
        self.path.parent.mkdir(parents=True, exist_ok=True)
        atomic_write(self.path, self._text(rows, header=True))


def read_rows(path: Path) -> list[dict]:
    """envelope.csv back as dicts: numbers as floats, flags as bool or None, text as text."""
    text_cols = {'probe', 'kind', 'sobol', 'mode', 'gain_set', 'status', 'outcome', 'reason', 'code_revision'}
    with open(path, newline='') as f:
        rows = list(csv.DictReader(f))
    for r in rows:
        for k, v in r.items():
            if k in text_cols:
                continue
            if k in ('failed', 'cmd_outside_eq28'):
                r[k] = None if v == '' else v == '1'
            else:
                try:
                    r[k] = float(v) if v != '' else None
                except (TypeError, ValueError):
                    pass
        r['seed'] = int(r['seed'])
    return rows
