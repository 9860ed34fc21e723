"""The runs of a study, as metrics dicts: from campaign folders (``runs/*/metrics.json``) or from
the run tables a report keeps beside it (so a committed report can be regenerated from the
committed tables alone): ``runs-<folder>.csv.gz``, gzip with no time stamp so the same table gives
the same bytes, or the plain ``runs-<folder>.csv`` of older reports."""
from __future__ import annotations

import csv
import gzip
import io
import json
import os
import re
from pathlib import Path

from quad_psmc.analysis.evaluation import DEFAULT_GAIN
from quad_psmc.analysis.metrics import cell_value, unflatten
from quad_psmc.campaign.results import DONE, KEY_COLUMNS, STATUS_COLUMNS, ResultsTable, atomic_write, run_id

#: campaign columns that are not metrics of the run
ROW_COLUMNS = ('overrides', 'status', 'reason', 'diverged_at_s', 'wall_s', 'engine', 'code_revision')


def force_gain_of(overrides: str) -> float:
    """The wind force gain an overrides text sets (the scenarios' own when it sets none)."""
    m = re.search(r'wind\.force_gain=\[?([0-9.eE+-]+)', overrides or '')
    return float(m.group(1)) if m else DEFAULT_GAIN


def _tag(m: dict, overrides: str, status: str, folder: str) -> dict:
    m['overrides'] = overrides or ''
    m['force_gain'] = force_gain_of(m['overrides'])
    m['campaign_status'] = status or 'finished'
    m['folder'] = folder
    if 'saturate=true' in m['overrides'].lower() and m.get('mode') == 'dsmc':
        m['saturate'] = True
    return m


def _faulted(m: dict, row: dict) -> dict:
    """A run that ended in a fault (no metrics): it counts as diverged for the claims."""
    m.update({k: row.get(k) for k in ('scenario', 'mode', 'gain_set') if row.get(k)})
    m['seed'] = int(float(row.get('seed') or 0))
    m['steps'], m['max_position_error_m'] = 0, None
    m['run_status'] = f"fault: {row.get('reason') or 'no reason recorded'}"
    return m


def load_folder(folder: Path) -> list[dict]:
    """Every run's metrics of one campaign folder; a run that ended in a fault (no metrics.json)
    from its row, as a faulted run."""
    runs, seen = [], set()
    for f in sorted(Path(folder).glob('runs/*/metrics.json')):
        m = json.loads(f.read_text())
        camp = m.get('campaign') or {}
        runs.append(_tag(m, camp.get('overrides', ''), camp.get('status', 'finished'), Path(folder).name))
        seen.add(f.parent.name)
    table = Path(folder) / 'runs.csv'
    if table.is_file():
        with table.open(newline='') as fh:
            for row in csv.DictReader(fh):
                if row.get('status') == 'fault' and run_id(row) not in seen:
                    runs.append(_tag(_faulted({}, row), row.get('overrides', ''), 'fault', Path(folder).name))
    return runs


#: the suffix of the run tables a report writes (it reads the plain ``.csv`` of older reports too)
TABLE_SUFFIX = '.csv.gz'


def report_table(folder: Path, name: str) -> Path:
    """The run table of campaign folder ``name`` kept in report folder ``folder``: the compressed
    one, else an older report's plain ``.csv`` where only that exists."""
    gz = Path(folder) / f'runs-{name}{TABLE_SUFFIX}'
    plain = Path(folder) / f'runs-{name}.csv'
    return plain if plain.is_file() and not gz.is_file() else gz


def write_table(src: Path, folder: Path, name: str) -> Path:
    """Keep campaign table ``src`` (a ``runs.csv``) in report folder ``folder`` as its compressed
    run table, written whole or not at all; an older plain table of that name is removed."""
    dest = Path(folder) / f'runs-{name}{TABLE_SUFFIX}'
    tmp = dest.with_name(dest.name + '.tmp')
    with Path(src).open('rb') as fin, tmp.open('wb') as raw:
        with gzip.GzipFile(filename='', mode='wb', fileobj=raw, mtime=0) as fout:
            fout.write(fin.read())
        raw.flush()
        os.fsync(raw.fileno())
    os.replace(tmp, dest)
    Path(folder, f'runs-{name}.csv').unlink(missing_ok=True)
    return dest


def _table_name(path: Path) -> str:
    name = Path(path).name.removesuffix(TABLE_SUFFIX).removesuffix('.csv')
    return name[len('runs-'):] if name.startswith('runs-') else name


def load_table(path: Path) -> list[dict]:
    """Every run of a ``runs.csv`` table, plain or gzip (the campaign's rows: metrics flattened
    into columns)."""
    out = []
    path = Path(path)
    name = _table_name(path)
    for row in _table_rows(path):
        m = _table_metrics(row)
        if row.get('status') == 'fault':
            _faulted(m, row)
        out.append(_tag(m, row.get('overrides', ''), row.get('status', ''), name))
    return out


def _table_metrics(row: dict) -> dict:
    """One table row's metrics (text cells or typed ones), nested again, with its campaign
    columns under ``campaign``."""
    m = unflatten({k: v for k, v in row.items() if k not in ROW_COLUMNS})
    m['campaign'] = {k: row.get(k, '') for k in ROW_COLUMNS}
    return m


def _table_rows(path: Path) -> list[dict]:
    raw = gzip.open(path, 'rb') if path.name.endswith('.gz') else path.open('rb')
    with raw, io.TextIOWrapper(raw, encoding='utf-8', newline='') as fh:
        return list(csv.DictReader(fh))


#: row columns kept as text when a table row becomes a campaign row again
_TEXT_COLUMNS = set(KEY_COLUMNS + STATUS_COLUMNS + ('gains_hash',)) - {'seed', 'diverged_at_s', 'wall_s'}


def _typed_row(row: dict) -> dict:
    """A table row with its cells as the campaign recorded them: numbers, bools and None. An
    empty metric cell is left out (the table has a column for every metric of every run)."""
    out = {}
    for k, v in row.items():
        if k in _TEXT_COLUMNS:
            out[k] = v
        elif v != '' or k in STATUS_COLUMNS:
            out[k] = cell_value(v)
    return out


def seed_folder(table: Path, folder: Path, specs, gains_hash, engine: str) -> tuple[int, int]:
    """Take into campaign folder ``folder`` the runs of report table ``table`` that its campaign
    would otherwise fly.

    A run is taken when the plan still has it (``specs``: the same scenario, mode, gain set, seed
    and overrides), it finished or diverged, it was flown by ``engine``, and with the gains its
    gain set has now (``gains_hash(spec)``, the campaign's digest). A run the folder already
    holds is left as it is. Runs are written as the campaign writes them (``runs/<id>/row.json``
    and ``metrics.json``; the metrics are the table's, as ``load_table`` reads them), keeping the
    code revision that flew them.

    Returns
    -------
    (int, int)
        The runs taken, and the runs of the plan the folder still lacks (left to fly).
    """
    folder = Path(folder)
    by_key = {s.key: s for s in specs}
    taken = 0
    for row in _table_rows(Path(table)):
        try:
            key = (row['scenario'], row['mode'], row['gain_set'], int(row['seed']))
        except (KeyError, ValueError):
            continue
        spec = by_key.get(key)
        d = folder / 'runs' / run_id(row)
        if (spec is None or row.get('status') not in DONE or row.get('overrides', '') != spec.overrides
                or row.get('engine') != engine or row.get('gains_hash') != gains_hash(spec)
                or (d / 'row.json').is_file()):
            continue
        typed = _typed_row(row)
        m = _table_metrics(typed)
        d.mkdir(parents=True, exist_ok=True)
        atomic_write(d / 'metrics.json', json.dumps(m, indent=2) + '\n')
        atomic_write(d / 'row.json', json.dumps(typed) + '\n')
        taken += 1
    held = ResultsTable(folder).load()   # and runs.csv from the rows, as the campaign keeps it
    return taken, sum(1 for k in by_key if held.get(k, {}).get('status') not in DONE)


def load(sources) -> list[dict]:
    """The runs of campaign folders and ``runs-*.csv`` or ``runs-*.csv.gz`` tables, in the order given."""
    runs = []
    for s in map(Path, sources):
        if s.is_file():
            runs += load_table(s)
        elif (s / 'runs').is_dir():
            runs += load_folder(s)
        else:
            raise FileNotFoundError(f'{s}: neither a campaign folder (runs/) nor a runs table (.csv, .csv.gz)')
    return runs
