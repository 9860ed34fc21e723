"""The study command: its campaign plan, a small study flown end to end in process, and the
same report regenerated from the run tables it keeps (no campaign folders)."""
import csv
import gzip
import io
import json
import shutil

import pytest

from quad_psmc.analysis.claims import SEED_INDEPENDENT
from quad_psmc.analysis.metrics import flatten, unflatten
from quad_psmc.campaign.engine import ROOT
from quad_psmc.campaign.results import code_revision
from quad_psmc.cli import study as cli
from quad_psmc.study import plan as P
from quad_psmc.study.runs import force_gain_of, load_table


def test_plan_folders_seeds_and_aliases():
    fs = P.folders(['dsmc', 'smc'], ['hand', 'paper'], [0, 1, 2], [0.1])
    assert [f.name for f in fs] == ['main', 'sat', 'wind-0.1', 'wind-0.1-sat']
    main = fs[0]
    assert main.aliases == {'smc': {'paper': 'hand'}}       # SMC's paper set is its hand set: flown once
    smc = [s for s in main.plan.specs if s.mode == 'smc']
    assert {s.gain_set for s in smc} == {'hand'}
    for scen in {s.scenario for s in smc}:
        seeds = sorted(s.seed for s in smc if s.scenario == scen)
        assert seeds == ([0] if scen in SEED_INDEPENDENT else [0, 1, 2]), scen
    assert len(smc) == 2 * 1 + 3 * 3
    assert {s.overrides for s in fs[1].plan.specs} == {'controller.dsmc.saturate=true'}
    wind = fs[2].plan.specs
    assert {s.scenario for s in wind} == {'case2_square_wind', 'table3_line_wind'}
    assert {s.gain_set for s in wind} == {'hand'} and all('wind.force_gain=[0.1,0.1,0.1]' in s.overrides
                                                          for s in wind)
    runs = [{'mode': 'smc', 'gain_set': 'hand', 'scenario': 'x', 'seed': 0}]
    assert P.with_aliases(runs, main.aliases)[1] == {**runs[0], 'gain_set': 'paper', 'aliased_from': 'hand'}


def test_force_gain_from_overrides_and_tables_round_trip():
    assert force_gain_of('duration=1.0;wind.force_gain=[0.1,0.1,0.1]') == 0.1
    assert force_gain_of('') == 0.2
    m = {'cse': [1.0, 2.0, 3.0, 4.0], 'phases': {'wind': {'window_s': [10.0, 30.0], 'cee': [0.5, 0, 1, 2],
                                                         'steps': 2000}},
         'solver_status_counts': {'Solve_Succeeded': 10}, 'saturate': True, 'run_status': 'finished'}
    assert unflatten({k: str(v) for k, v in flatten(m).items()}) == m


@pytest.mark.timeout(900)
def test_a_small_study_end_to_end_and_again_from_its_tables(tmp_path, capsys):
    out, runs = tmp_path / 'report', tmp_path / 'runs'
    args = ['--out', str(out), '--runs', str(runs), '--modes', 'dsmc', '--seeds', '0-1', '--gain-sets', 'hand',
            '--wind-gains', '', '--workers', '2', '--no-figures', '--tuning', str(tmp_path / 'none')]
    assert cli.main(args) == 0
    text = (out / 'REPORT.md').read_text()
    for s in ('## How to read the verdicts', '## The claims at a glance', '## Gain set `hand`',
              '## Table 3 beside the paper', '## Chattering',
              '## Rescues and solver fallbacks', '| *vacuous* |', 'calibrated, not tested'):
        assert s in text, s
    doc = json.loads((out / 'verdicts.json').read_text())
    hand = {r['id']: r for r in doc['verdicts']['hand']}
    assert len(hand) == 21
    c1 = hand['dsmc_torque_limits_case1']          # case 1 has no random element: one run
    assert c1['n_runs'] == 1 and c1['ci_low'] is None and c1['verdict'] == 'holds'   # hand DSMC: 2.6 of the range
    assert hand['dsmc_limits_wind_case2']['n_runs'] == 2     # decided over the two seeds' gusts
    assert hand['psmc_within_bounds']['verdict'] == 'not tested'      # no PSMC flown
    rows = load_table(out / 'runs-main.csv.gz')
    assert len(rows) == 2 + 3 * 2 and {r['mode'] for r in rows} == {'dsmc'}
    # the same report from the run tables alone (the campaign folders gone); the changed-verdict list
    # compares with the verdicts.json there
    first = [(r['id'], r['verdict'], r['median'], r['n_runs']) for r in hand.values()]
    (out / 'verdicts.json').write_text(json.dumps({'verdicts': {'hand': [dict(r, verdict='vacuous') if r is c1 else r
                                                                         for r in hand.values()]}}))
    for d in runs.iterdir():
        for f in (d / 'runs').glob('*/metrics.json'):
            f.unlink()
        (d / 'runs').rename(d / 'gone')
    assert cli.main(args + ['--report-only']) == 0
    again = json.loads((out / 'verdicts.json').read_text())['verdicts']['hand']
    assert [(r['id'], r['verdict'], r['median'], r['n_runs']) for r in again] == first
    changed = (out / 'REPORT.md').read_text().split('## Verdicts changed since the previous report')[1]
    assert 'claim 1 (DSMC exceeds the pitch and yaw torque limits in case 1): **vacuous**' in changed
    # --reuse-tables: the campaign folders gone, a run is taken from the table only if the plan has
    # it, it finished or diverged, in process, with the gains it has now; it keeps its code revision
    table = out / 'runs-main.csv.gz'
    with gzip.open(table, 'rt', newline='') as fh:
        rows = list(csv.DictReader(fh))
    rows[0]['gains_hash'] = rows[1]['gains_hash'] = 'other'       # flown with other gains
    rows[2]['code_revision'] = 'abc123'
    rows[3]['status'] = 'fault'
    rows[4]['engine'] = 'graph'
    rows.append(dict(rows[5], gain_set='paper'))                 # not in this plan
    _write_table(table, rows)
    shutil.rmtree(runs)
    capsys.readouterr()
    assert cli.main(args + ['--reuse-tables']) == 0
    err = capsys.readouterr().err
    assert 'study: main: 4 runs taken from' in err and '(the same gains); 4 to fly' in err
    assert 'study: main: 8/8 runs' in err
    again = json.loads((out / 'verdicts.json').read_text())['verdicts']['hand']
    assert [(r['id'], r['verdict'], r['median'], r['n_runs']) for r in again] == first
    kept = {(r['scenario'], r['seed']): r for r in load_table(table)}
    assert kept[(rows[2]['scenario'], int(rows[2]['seed']))]['campaign']['code_revision'] == 'abc123'
    for i in (0, 1, 3, 4):
        assert kept[(rows[i]['scenario'], int(rows[i]['seed']))]['campaign']['code_revision'] == code_revision(ROOT)
    assert len(kept) == 8 and {r['gain_set'] for r in kept.values()} == {'hand'}
    # a taken run's row holds what a flown run's of the same scenario holds, with the same types
    assert rows[1]['scenario'] == rows[2]['scenario'] == 'case2_square_wind'
    flown, taken = (json.loads((runs / 'main' / 'runs' / f"{rows[i]['scenario']}-dsmc-hand-{rows[i]['seed']}"
                                / 'row.json').read_text()) for i in (1, 2))
    assert {k for k, v in flown.items() if v is not None} <= taken.keys() <= flown.keys()
    assert {k: type(v) for k, v in taken.items() if v is not None} == {
        k: type(v) for k, v in flown.items() if v is not None}
    assert taken['diverged_at_s'] is None and isinstance(taken['wall_s'], float) and taken['reason'] == ''
    # a study stopped part way (two runs missing from the folder) takes them on the next call
    for i in (2, 5):
        shutil.rmtree(runs / 'main' / 'runs' / f"{rows[i]['scenario']}-dsmc-hand-{rows[i]['seed']}")
    assert cli.main(args + ['--reuse-tables']) == 0
    err = capsys.readouterr().err
    assert 'study: main: 2 runs taken from' in err and '(the same gains); 0 to fly' in err
    assert cli.main(args + ['--reuse-tables', '--engine', 'graph']) == 2
    assert '--reuse-tables: in-process studies only' in capsys.readouterr().err


def _write_table(path, rows):
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=list(rows[0]), lineterminator='\n')
    w.writeheader()
    w.writerows(rows)
    with gzip.open(path, 'wt', newline='') as fh:
        fh.write(buf.getvalue())


def test_bad_arguments_are_one_line_errors(capsys):
    assert cli.main(['--out', '/tmp/x', '--wind-gains', 'abc']) == 2
    err = capsys.readouterr().err.strip()
    assert err == "study: error: --wind-gains 'abc': expected numbers (N s/m), e.g. 0.05,0.1"
    assert cli.main(['--out', '/tmp/x', '--modes', 'pid']) == 2
    assert 'unknown mode' in capsys.readouterr().err


def test_an_interrupted_study_writes_no_report_and_exits_130(tmp_path, monkeypatch):
    from quad_psmc.campaign.engine import Counts
    from quad_psmc.study import run as R

    class Stopped:
        def __init__(self, *a, **k):
            pass

        def run(self, client=None):
            return Counts(total=10, done=3, interrupted=True)
    monkeypatch.setattr(R, 'Campaign', Stopped)
    monkeypatch.setattr(R, 'connect', lambda opts: (None, None))
    monkeypatch.setattr(R, 'close', lambda client, cluster: None)
    out = tmp_path / 'report'
    assert cli.main(['--out', str(out), '--runs', str(tmp_path / 'runs'), '--modes', 'dsmc', '--seeds', '0',
                     '--gain-sets', 'hand', '--wind-gains', '']) == 130
    assert not (out / 'REPORT.md').exists() and not (out / 'verdicts.json').exists()


def test_a_run_that_faulted_counts_as_diverged(tmp_path):
    """A fault row (no metrics.json) is loaded from runs.csv: the claim it is about fails, not vanishes."""
    import csv
    from quad_psmc.analysis.evaluation import evaluate
    from quad_psmc.study.runs import load_folder
    camp = tmp_path / 'main'
    (camp / 'runs').mkdir(parents=True)
    rows = [{'scenario': 'case2_square_wind', 'mode': 'nmpc', 'gain_set': 'g', 'seed': s, 'overrides': '',
             'status': 'fault', 'reason': 'EstimatorDiverged: estimator diverged at t=3.1 s'} for s in range(3)]
    with (camp / 'runs.csv').open('w', newline='') as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    runs = load_folder(camp)
    assert len(runs) == 3 and runs[0]['run_status'].startswith('fault: EstimatorDiverged')
    from quad_psmc.analysis.claims import CLAIMS_BY_ID
    v = evaluate(runs, 'g', range(3), claims=[CLAIMS_BY_ID['nmpc_wind_deviation_case2']], n_boot=200)[0]
    assert v.verdict == 'does not hold' and v.decision.median >= 1e12


def test_report_only_draws_no_figures_unless_asked():
    a = cli.config_from_args(cli.parser().parse_args(['--out', 'x', '--report-only']), [])
    b = cli.config_from_args(cli.parser().parse_args(['--out', 'x', '--report-only', '--figures']), [])
    c = cli.config_from_args(cli.parser().parse_args(['--out', 'x']), [])
    assert (a.figures, b.figures, c.figures) == (False, True, True)


def test_changes_since_the_previous_report_print_both_numbers_as_the_report_does():
    from quad_psmc.analysis.claims import CATALOGUE
    from quad_psmc.analysis.evaluation import ClaimVerdict
    from quad_psmc.analysis.verdicts import Decision
    from quad_psmc.study.report import changes
    c9, c10 = CATALOGUE[8], CATALOGUE[9]
    table = {'tuned': [ClaimVerdict(c9, 'tuned', Decision('equivalent', 20, 20, 1.00694, 1.0061, 1.0092)),
                       ClaimVerdict(c10, 'tuned', Decision('holds', 1, 1, 0.338))]}
    previous = {'tuned': [{'id': c9.id, 'verdict': 'does not hold', 'median': 1.006941369379701,
                           'criterion': '< 1'},
                          {'id': c10.id, 'verdict': 'holds', 'median': 0.3}]}
    lines = changes(previous, table)
    assert lines == [f'- `tuned` claim 9 ({c9.text}): **does not hold** (1.01, criterion < 1) -> **equivalent** '
                     f'(1.01 [1.01, 1.01] (n = 20), criterion {c9.criterion.text()}).']
    assert changes({'tuned': [{'id': c9.id, 'verdict': 'equivalent'}, {'id': c10.id, 'verdict': 'holds'}]},
                   table) == ['None.']
    assert changes({}, table)[1] == f'- `tuned` claim 10 ({c10.text}): new, **holds**.'


def test_the_committed_report_is_what_its_run_tables_decide(tmp_path):
    """docs/report/verdicts.json comes from docs/report/runs-*.csv.gz with today's claims: a claim or a
    verdict rule changed without regenerating the report fails here."""
    import shutil
    from pathlib import Path
    report = Path(__file__).resolve().parents[1] / 'docs' / 'report'
    committed = json.loads((report / 'verdicts.json').read_text())
    out = tmp_path / 'report'
    out.mkdir()
    for f in report.glob('runs-*.csv.gz'):
        shutil.copy(f, out / f.name)
    assert cli.main(['--out', str(out), '--runs', str(tmp_path / 'gone'), '--report-only',
                     '--gain-sets', ','.join(committed['verdicts']), '--seeds', '0-19']) == 0
    again = json.loads((out / 'verdicts.json').read_text())
    for g, rows in committed['verdicts'].items():     # every field: text, criterion, numbers, caveats,
        assert again['verdicts'][g] == rows, g        # the decisions at each wind gain
    assert again['seeds'] == committed['seeds'] and again['instances'] == committed['instances']


def test_a_report_keeps_its_run_tables_compressed_and_reads_older_plain_ones(tmp_path):
    from quad_psmc.study.runs import load_table, report_table, write_table
    src = tmp_path / 'runs.csv'
    src.write_text('scenario,mode,gain_set,seed,overrides,status,prmse_cm\n'
                   'table3_line,dsmc,tuned,0,,finished,0.25\n')
    rep = tmp_path / 'report'
    rep.mkdir()
    (rep / 'runs-main.csv').write_text(src.read_text())          # an older report's plain table
    assert report_table(rep, 'main') == rep / 'runs-main.csv'
    plain = load_table(rep / 'runs-main.csv')
    assert plain[0]['prmse_cm'] == 0.25 and plain[0]['folder'] == 'main'
    out = write_table(src, rep, 'main')
    assert out == rep / 'runs-main.csv.gz' == report_table(rep, 'main')
    assert not (rep / 'runs-main.csv').exists() and not list(rep.glob('*.tmp'))
    assert load_table(out) == plain
    first = out.read_bytes()
    write_table(src, rep, 'main')
    assert out.read_bytes() == first                              # no time stamp: the same bytes
    assert report_table(rep, 'wind-0.1') == rep / 'runs-wind-0.1.csv.gz'
