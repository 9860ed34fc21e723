"""The tuning plan (tools/tuning_plan.py): every step is one `tune` command its parser accepts,
the budget levels bring every (mode, seed) up in turn, the estimate is trials x trial cost, and a
step is done exactly when the stored record holds its budget."""
import importlib.util
import shlex
from pathlib import Path

import pytest

from quad_psmc.cli.study import parser as study_parser
from quad_psmc.cli.tune import parser
from quad_psmc.io.config import TUNING_SEEDS

ROOT = Path(__file__).resolve().parents[1]
spec = importlib.util.spec_from_file_location('tuning_plan', ROOT / 'tools' / 'tuning_plan.py')
plan = importlib.util.module_from_spec(spec)
spec.loader.exec_module(plan)


def _records(n_dsmc0: int) -> dict:
    return {'dsmc-s0': {'name': 'dsmc-s0', 'mode': 'dsmc', 'trials': n_dsmc0, 'trials_wall_s': 2.0 * n_dsmc0,
                        'sessions': [{'load_avg_at_start': [1.5, 1, 1]}]}}


def test_steps_are_tune_commands_with_equal_budgets_in_turn():
    st = plan.steps(_records(60))
    tunes = [s for s in st if s['cmd'].startswith('ros2 run quad_psmc tune')]
    for s in tunes:
        args = parser().parse_args(shlex.split(s['cmd'])[4:])
        assert args.mode in plan.CHEAP + plan.MPC
    main = [s for s in tunes if ' --trials ' in s['cmd'] and '--leave-out' not in s['cmd']
            and '--effort-weight' not in s['cmd']]
    assert len(main) == len(plan.LEVELS) * len(TUNING_SEEDS) * 5
    # within the cheap modes, every (mode, seed) reaches a level before any goes to the next one
    cheap = [s for s in main if s['cmd'].split()[4] in plan.CHEAP]
    levels = [int(s['cmd'].split('--trials ')[1]) for s in cheap]
    assert levels == sorted(levels) and levels[0] == plan.LEVELS[0]
    # done exactly when the record holds the budget; the estimate is new trials x measured cost
    d0 = {s['what']: s for s in main if s['what'].startswith('dsmc-s0 ')}
    assert [d0[f'dsmc-s0 to {lv}']['done'] for lv in plan.LEVELS] == [True, True, False, False, False]
    assert d0['dsmc-s0 to 100']['est_s'] == pytest.approx(40 * 2.0)
    assert not any(s['done'] for s in main if s['what'].startswith('dsmc-s1 '))
    assert any('study' in s['cmd'] and '--seeds 20-39' in s['cmd'] and '--gain-sets hand ' in s['cmd'] for s in st)
    assert any('tuned-s0,tuned-s1,tuned-s2,tuned-s3,tuned-s4' in s['cmd'] for s in st)
    assert sum('--leave-out' in s['cmd'] for s in st) == 5 * 5 * len(plan.LEVELS)
    studies = {s['what']: study_parser().parse_args(shlex.split(s['cmd'])[4:]) for s in st
               if s['cmd'].startswith('ros2 run quad_psmc study')}
    effort = next(a for w, a in studies.items() if 'effort-weight' in w)
    assert effort.gain_sets == 'tuned-s0,tuned-w0,tuned-w30' and effort.wind_gains == ''
    assert {a.out for a in studies.values()} >= {'docs/report/effort', 'docs/report/hand-20-39'}


def test_trial_cost_is_measured_where_stored():
    c, src = plan.trial_cost('dsmc', _records(10))
    assert c == 2.0 and 'measured over 10 stored trials (the studies flown alone), load 1.5-1.5' in src
    # a study flown beside other work is left out while one flown alone exists
    busy = {'name': 'dsmc-s1', 'mode': 'dsmc', 'trials': 10, 'trials_wall_s': 80.0,
            'sessions': [{'load_avg_at_start': [9.0, 1, 1]}]}
    c, src = plan.trial_cost('dsmc', dict(_records(10), **{'dsmc-s1': busy}))
    assert c == 2.0 and 'over 10 stored' in src
    c, src = plan.trial_cost('dsmc', {'dsmc-s1': busy})
    assert c == 8.0 and 'flown alone' not in src and 'load 9.0-9.0' in src
    c, src = plan.trial_cost('nmpc', {})
    assert c >= plan.GUESS_S['nmpc'] and src
