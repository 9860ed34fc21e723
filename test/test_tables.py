"""Tables for people (analysis/tables.py, the analyser's default output): no wider than 100
columns, aligned, every number the metric rounded to three significant digits."""
from __future__ import annotations

import json
import math
import re

import numpy as np
import pytest

from quad_psmc.analysis.evaluation import value_text
from quad_psmc.analysis.formatting import fmt_sig
from quad_psmc.analysis.tables import compact_table, wide_table
from quad_psmc.campaign import summary
from quad_psmc.cli.analyze import main as analyze_main
from test_analyze import SCEN, make_run


def row(mode, scenario='case2_square_wind', scale=1.0, phases=('wind',), seed=1, **kw):
    r = {'bag': f'/tmp/runs/{scenario}-{mode}-{seed}/bag', 'scenario': scenario, 'mode': mode, 'seed': seed,
         'gain_set': 'tuned', 'steps': 5000, 't0_s': 0.0, 't1_s': 49.99, 'prmse_cm': 13.190747 * scale,
         'armse_deg': 0.5806 * scale, 'max_position_error_m': 0.4608982 * scale,
         'cee': [0.2304014 * scale, 0.07498266 * scale, 0.0577156 * scale, 0.000186632 * scale],
         'compute_time_ms': {'mean': 0.16, 'p50': 0.1, 'p99': 1.0319482 * scale, 'max': 4.65},
         'bound_violations_cmd': {'any_steps': int(12 * scale)}, 'run_status': 'finished', 'skipped': {}}
    windows = {'wind': [10.0, 30.0], 'mass_variation': [10.0, 30.0], 'input_disturbance': [40.0, 50.0]}
    r['phases'] = {p: {'window_s': windows[p], 'max_position_error_m': 0.3712345 * scale} for p in phases}
    r.update(kw)
    return r


PHASE_KEY = {'gusts': 'wind', 'mass': 'mass_variation', 'du': 'input_disturbance'}


def expected(r, name):
    """The metric a compact column named ``name`` (header lines joined) shows."""
    fixed = {'PRMSE [cm]': r['prmse_cm'], 'ARMSE [deg]': r['armse_deg'], 'max err [m]': r['max_position_error_m'],
             'compute p99 [ms]': r['compute_time_ms']['p99'], 'bound viol.': r['bound_violations_cmd']['any_steps']}
    if name in fixed:
        return fixed[name]
    m = re.fullmatch(r'max err (\w+) \[m\]', name)
    if m:
        return r['phases'][PHASE_KEY[m.group(1)]]['max_position_error_m']
    m = re.fullmatch(r'CEE (\w+) \[.*\]', name)
    assert m, name
    return (r['cee'] or [None] * 4)[['T', 'tau_x', 'tau_y', 'tau_z'].index(m.group(1))]


def parse(text, labels):
    """{(block title, row label): {column name: cell}} from the compact table's text; ``labels``:
    the row labels expected (the first column is left-aligned, the others right-aligned)."""
    out = {}
    for b in text.split('\n\n'):
        lines = b.splitlines()
        head = [i for i, ln in enumerate(lines) if ln.startswith('controller')]
        if not head:
            continue
        h1, h2 = lines[head[0]], lines[head[0] + 1]
        rows = [ln for ln in lines[head[0] + 2:] if ln and not ln.startswith(' ')]
        row_label = [max((lab for lab in labels if ln.startswith(lab + ' ')), key=len) for ln in rows]
        width0 = max([len('controller')] + [len(lab) for lab in row_label])
        ends = sorted(set.intersection({m.end() for m in re.finditer(r'\S+', h2)},
                                       *({m.end() for m in re.finditer(r'\S+', ln)} for ln in rows)))
        title = ' '.join(lines[:head[0]])
        for ln, label in zip(rows, row_label):
            assert ln[:width0].strip() == label
            cells, prev = {}, width0
            for e in ends:
                cells[f'{h1[prev:e].strip()} {h2[prev:e].strip()}'.strip()] = ln[prev:e].strip()
                prev = e
            out[(title, label)] = cells
    return out


def test_fmt_sig():
    assert fmt_sig(13.190747) == '13.2' and fmt_sig(0.4608982) == '0.461' and fmt_sig(0.000186632) == '1.87e-04'
    assert fmt_sig(9.9996) == '10.0' and fmt_sig(1234.5) == '1230' and fmt_sig(37000.0) == '3.70e+04'
    assert fmt_sig(0) == '0' and fmt_sig(0.0) == '0' and fmt_sig(None) == '-' and fmt_sig(12) == '12'
    assert fmt_sig(float('nan')) == 'nan' and fmt_sig(-0.0123456) == '-0.0123'
    # prose (claims, study verdicts, campaign summaries): the same rounding without trailing zeros
    assert fmt_sig(0.42, strip=True, unit='m') == '0.42 m' and fmt_sig(9.9996, strip=True) == '10'
    assert fmt_sig(37000.0, strip=True) == '3.7e+04' and fmt_sig(0.000186632, strip=True) == '1.87e-04'
    assert fmt_sig(1.0e-5, strip=True) == '1e-05' and fmt_sig(1234.5, strip=True) == '1230'
    assert fmt_sig(13.190747, 4, strip=True) == '13.19' and fmt_sig(8.2, 4) == '8.200'
    assert fmt_sig(None, none='n/a', unit='m') == 'n/a' and fmt_sig(float('inf'), nonfinite='-') == '-'
    assert fmt_sig(3, unit='runs') == '3 runs' and fmt_sig(True) == 'true' and fmt_sig('x') == 'x'
    # five digits (the paper's Table 3 column): fixed up to 1e5, no digit hidden in an exponent
    assert fmt_sig(45407.0, 5, strip=True) == '45407' and fmt_sig(123456.0, 5) == '1.2346e+05'
    assert fmt_sig(2.2729e-4, 5, strip=True) == '2.2729e-04'
    # numpy scalars are numbers like the Python ones
    assert fmt_sig(np.int64(3), unit='m') == '3 m' and fmt_sig(np.float32(0.123456)) == '0.123'
    assert fmt_sig(np.bool_(False)) == 'false' and fmt_sig(np.float64('nan'), nonfinite='-') == '-'


def test_the_call_sites_wrappers():
    assert value_text(None, 'm') == '-' and value_text(0.4204, 'm') == '0.42 m' and value_text(3, 'runs') == '3 runs'
    assert value_text(1e12) == 'diverged' and value_text(-3e12) == '-diverged'
    assert value_text(np.int64(10 ** 13)) == 'diverged'
    assert value_text(float('nan')) == '-' and value_text(9.99e11) == '9.99e+11'
    assert summary._g(float('inf')) == '-' and summary._g(None) == '-' and summary._g(13.190747) == '13.2'


@pytest.mark.parametrize('rows', [
    [row('dsmc'), row('nmpc', scale=0.55), row('psmc', scale=0.61)],
    # case 3: two disturbance windows, a diverged run, two seeds of one controller
    [row('dsmc', 'case3_helix_mismatch', phases=('mass_variation', 'input_disturbance')),
     row('psmc', 'case3_helix_mismatch', scale=8123.4, phases=('mass_variation', 'input_disturbance'),
         run_status='lockstep stalled at step 4123 (t=41.23 s): no input from controller (/quad/cmd) within 5 s'),
     row('nmpc', 'case3_helix_mismatch', phases=('mass_variation', 'input_disturbance'), seed=1),
     row('nmpc', 'case3_helix_mismatch', phases=('mass_variation', 'input_disturbance'), seed=2, scale=1.1)],
    # several scenarios, a run without a scenario, a missing metric
    [row('dsmc'), row('ibc', 'table3_line', phases=()), row('smc', scenario=None, phases=(), cee=None)],
])
def test_compact_table_fits_100_columns_and_rounds_the_metrics(rows):
    text = compact_table(rows)
    assert max(len(ln) for ln in text.splitlines()) <= 100, text
    labels = [r['mode'] + (f" seed {r['seed']}" if sum(x['mode'] == r['mode'] for x in rows) > 1 else '')
              for r in rows]
    table = parse(text, labels)
    assert len(table) == len(rows), text
    for r, label in zip(rows, labels):
        (title, _), cells = next((k, v) for k, v in table.items() if k[1] == label
                                 and k[0].startswith(r['scenario'] or 'scenario unknown'))
        assert {'PRMSE [cm]', 'compute p99 [ms]', 'bound viol.'} <= set(cells), cells
        for name, cell in cells.items():
            want = expected(r, name)
            if want is None:
                assert cell == '-'
            else:
                assert float(cell) == pytest.approx(want, rel=5.01e-3, abs=1e-12), (label, name, cell, want)
        assert len(cells) >= 7 + len(r['phases']) if r['cee'] else 3


def test_compact_table_is_aligned_and_names_units():
    text = compact_table([row('dsmc'), row('nmpc', scale=0.5)])
    lines = text.splitlines()
    assert lines[0].startswith('case2_square_wind, gains tuned, 50 s; wind gusts 10-30 s')
    head, units = lines[1], lines[2]
    for unit in ('[cm]', '[m]', 'gusts [m]', '[N^2]', '[(N m)^2]', 'p99 [ms]'):
        assert unit in units
    # right-aligned numbers: each value ends where its header ends
    ends = {m.end() for m in re.finditer(r'\S+', head)} & {m.end() for m in re.finditer(r'\S+', units)}
    for ln in lines[3:5]:
        cells = [m.end() for m in re.finditer(r'\S+', ln)][1:]
        assert len(cells) == 9 and set(cells) <= ends, (head, ln)


def test_narrow_width_leaves_out_columns_and_says_so():
    text = compact_table([row('dsmc'), row('nmpc')], width=80)
    assert max(len(ln) for ln in text.splitlines()) <= 80
    assert 'Left out to fit 80 columns' in text and 'PRMSE' in text


def test_fault_and_skipped_metrics_are_notes():
    r = row('psmc', run_status='stopped by SIGINT at step 10',
            skipped={'armse_deg': 'no /quad/controller/attitude_ref'})
    text = compact_table([r])
    assert '- psmc: run ended: stopped by SIGINT at step 10' in text
    assert 'psmc: skipped armse_deg (no /quad/controller/attitude_ref)' in text


def test_wide_table_has_every_column():
    text = wide_table([row('dsmc')])
    for col in ('CSE tau_x', 'CEE tau_z', 'settle', 'fallbacks', 'status', 'max err gusts'):
        assert col in text


def test_analyze_formats(tmp_path, capsys):
    bag = make_run(tmp_path, scenario=SCEN)
    assert analyze_main([str(bag)]) == 0
    out = capsys.readouterr().out
    assert max(len(ln) for ln in out.splitlines()) <= 100 and 'controller' in out
    assert not any(ln.startswith('|') for ln in out.splitlines())
    assert analyze_main([str(bag), '--format', 'md']) == 0
    assert capsys.readouterr().out.splitlines()[2].startswith('| controller |')
    assert analyze_main([str(bag), '--format', 'md', '--wide']) == 0
    assert '| CSE tau_x |' in capsys.readouterr().out
    assert analyze_main([str(bag), '--format', 'json']) == 0
    m = json.loads(capsys.readouterr().out)
    assert m['max_position_error_m'] == pytest.approx(0.5)
    assert analyze_main([str(bag), '--format', 'csv']) == 0
    csv_lines = capsys.readouterr().out.splitlines()
    assert len(csv_lines) == 2 and 'cee.tau_x' in csv_lines[0]
    assert analyze_main([str(bag), '--wide']) == 0
    assert 'CSE tau_x' in capsys.readouterr().out
    assert not math.isnan(m['prmse_cm'])


def test_analyze_into_a_closed_pipe_is_quiet(tmp_path):
    """``analyze BAG | head -1``: the reader closes the pipe early; no traceback, exit 0."""
    import subprocess
    import sys
    bag = make_run(tmp_path, scenario=SCEN)
    p = subprocess.Popen([sys.executable, '-m', 'quad_psmc.cli.analyze', str(bag), '--wide', '--format', 'md'],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    p.stdout.close()                 # nobody reads: the first write meets a broken pipe
    err = p.stderr.read().decode()
    assert p.wait(timeout=60) == 0 and err == '', err
