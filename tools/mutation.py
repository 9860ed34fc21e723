#!/usr/bin/env python3
"""Mutation testing of the maths modules with mutmut; run it through tools/mutation.sh.

    tools/mutation.sh [--jobs N] [--keep] [--show] [MODULE...]

MODULE is a module of the package by name, with or without its sub-package: ``model``,
``core.model``, ``quad_psmc.core.model``, ``dryden``, ``wind/dryden`` ... (found under
src/quad_psmc/quad_psmc, so the names work before and after the layout move). Without modules:
the default set below. Prints killed / survived / equivalent per module and the total score
``killed / (mutants - equivalent)``; exits 1 if a non-equivalent mutant survives.

How: the package, test/ and pytest.ini are copied to ``.mutation/`` (gitignored, rebuilt on every
run unless ``--keep``), where a generated ``setup.cfg`` configures mutmut (``.mutation/mutants/``
is mutmut's own copy). mutmut runs every mutant against the tests that execute its function,
drawn from the fast subset TESTS (the per-mutant run stays well under 60 s). Mutants listed as
equivalent in docs/mutation.md (``| `module.mangled_name__mutmut_N` | reason |``) are excluded from
the score; one listed there that no longer survives is reported as stale.
"""
from __future__ import annotations

import argparse
import ast
import json
import math
import os
import re
import shutil
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PKG = ROOT / 'src' / 'quad_psmc' / 'quad_psmc'
WORK = ROOT / '.mutation'
DOC = ROOT / 'docs' / 'mutation.md'
SEP = '\u01c1'   # mutmut's class/method separator in mangled names

#: modules run without arguments
DEFAULT = ['model', 'trajectories', 'disturbances', 'wind.dryden', 'wind.spectra', 'metrics', 'base', 'dsmc', 'smc',
           'ibc', 'nmpc', 'psmc', 'ocp.dynamics', 'ocp.flatness', 'core.step', 'io.record', 'bag_reader']

#: functions left out per module, with the reason (docs/mutation.md repeats it): what is not
#: mathematics (parsing, validation messages, file output, the command line)
EXCLUDE = {
    'model': ({'QuadParams.from_dict', 'QuadParams.validate'}, 'parameter-file parsing and validation'),
    'trajectories': ({'trajectory_params'}, 'signature introspection for the scenario tools'),
    'dryden': ({'DrydenParams.__post_init__', 'DrydenParams.from_dict', 'DrydenParams.keys',
                'DrydenParams.to_dict', 'write_sample', 'statistics_report', '_Parser.error', 'main'},
               'parameter validation, file output and the command line'),
}
#: modules where only these functions are mathematics (the rest reads files)
ONLY = {
    'bag_reader': ({'quaternions_to_euler'},
                   'only the quaternion conversion is mathematics; the rest parses storage files'),
    'io.record': ({'align', 'status_series', 'status_strings', 'expand_status', 'RunArrays.from_data',
                   'RunArrays.steps', 'RunArrays.status_strings', 'RunArrays.status_series'},
                  'only the alignment of the read series is in scope; the rest lays out runs as records'),
}

#: the fast test subset that drives the mutants (mutmut runs, per mutant, only those of these
#: tests that execute the mutated function)
TESTS = ['test/test_equations_model.py', 'test/test_equations_controllers.py', 'test/test_equations_dryden.py',
         'test/test_equations_metrics.py', 'test/test_properties.py', 'test/test_model.py', 'test/test_metrics.py',
         'test/test_dsmc.py', 'test/test_ibc_smc.py', 'test/test_disturbances.py', 'test/test_dryden.py',
         'test/test_trajectories.py', 'test/test_control_step.py',
         *(f'test/test_mpc.py::test_{t}' for t in (
             'paper_sets_are_table2_verbatim', 'bad_gains_give_one_line_errors', 'specific_gain_errors',
             'psmc_predicted_surfaces_and_reference_law', 'flatness_attitude_realises_the_acceleration',
             'numpy_and_casadi_integrators_agree'))]
#: left out of the subset: whole closed-loop flights (seconds each, and they run for every mutant of
#: the plant and the laws; the equation tests pin those functions directly), long statistical
#: records, timing checks, subprocesses (they would import the unmutated package), the CLI, and the
#: compiled-solver check (a mutated cost would wait 10-15 s for a C build; the uncompiled tests pin it)
DESELECT = ('not (tracks_every_trajectory or shipped_scenarios or recovers_case1 or disturbances_move_the_vehicle '
            'or same_seed_same_run or saturate_option_clips or integral_removes or constant_disturbance_offsets '
            'or paper_gains_diverge or test_std_matches_sigma or test_cross_covariances or test_autocorrelation '
            'or test_psd_linear or test_psd_angular or test_stationary_from_t0 or test_step_cost '
            'or test_write_sample_and_cli or test_cli_module_bad_arg or compiled_solver_gives_the_same_plan)')
#: lines never mutated: the wording of error messages and warnings (validation tests pin it where
#: it matters) and string-only continuation lines of such messages
DO_NOT_MUTATE = [r'raise \w+(Error|Exception|Unavailable)\(', r'warnings\.warn\(', r'^\s*f?[\'"][^\'"]*[\'"]\)*,?\s*$']

KILLED = {1, 3}
TIMEOUT = {36, 24, -24, 152, 255}
CRASHED = {-11, -9}
NO_TESTS = {5, 33}


def find_module(name: str) -> Path:
    """The .py file of module ``name`` under the package (unique match on the path's tail)."""
    rel = name.removeprefix('quad_psmc.').removesuffix('.py').replace('.', '/')
    hits = [p for p in PKG.rglob('*.py') if p.relative_to(PKG).with_suffix('').as_posix() == rel
            or p.relative_to(PKG).with_suffix('').as_posix().endswith('/' + rel)]
    if len(hits) != 1:
        where = ', '.join(str(h.relative_to(PKG)) for h in hits) or 'none'
        sys.exit(f'mutation: module {name!r} must match exactly one file under {PKG.relative_to(ROOT)} ({where})')
    return hits[0]


def functions(path: Path) -> list[str]:
    """Top-level functions and methods (``Class.method``) that mutmut mutates (not decorated ones
    except classmethods/staticmethods)."""
    out = []

    def plain(fn):
        return all(isinstance(d, ast.Name) and d.id in ('classmethod', 'staticmethod') for d in fn.decorator_list)
    for node in ast.parse(path.read_text()).body:
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)) and plain(node):
            out.append(node.name)
        elif isinstance(node, ast.ClassDef):
            out += [f'{node.name}.{f.name}' for f in node.body
                    if isinstance(f, (ast.FunctionDef, ast.AsyncFunctionDef)) and plain(f)]
    return out


def mangled(qual: str) -> str:
    if '.' in qual:
        cls, meth = qual.split('.')
        return f'x{SEP}{cls}{SEP}{meth}'
    return f'x_{qual}'


class Module:
    def __init__(self, name: str):
        self.path = find_module(name)
        self.rel = self.path.relative_to(PKG)
        self.short = self.path.stem
        self.dotted = 'quad_psmc.' + self.rel.with_suffix('').as_posix().replace('/', '.')
        allf = functions(self.path)
        if self.short in ONLY:
            self.functions = [f for f in allf if f in ONLY[self.short][0]]
        else:
            self.functions = [f for f in allf if f not in EXCLUDE.get(self.short, (set(),))[0]]
        self.patterns = [f'{self.dotted}.{mangled(f)}__mutmut_*' for f in self.functions]

    def short_key(self, key: str) -> str:
        return self.short + key[len(self.dotted):]


def retest_survivors(modules: list[Module]) -> int:
    """Mark the surviving mutants of ``modules`` as unchecked, so the next mutmut run (on the kept
    copy, with the current tests) checks only those. Returns how many."""
    n = 0
    for m in modules:
        meta = WORK / 'mutants' / 'src' / 'quad_psmc' / (m.rel.as_posix() + '.meta')
        if not meta.is_file():
            sys.exit(f'mutation: no earlier run of {m.short} in {WORK.relative_to(ROOT)} to retest')
        data = json.loads(meta.read_text())
        prefixes = tuple(f'{m.dotted}.{mangled(f)}__mutmut_' for f in m.functions)
        for key, code in data['exit_code_by_key'].items():
            if key.startswith(prefixes) and code is not None and code not in KILLED | TIMEOUT | CRASHED:
                data['exit_code_by_key'][key] = None
                n += 1
        meta.write_text(json.dumps(data))
    return n


def prepare(modules: list[Module], keep: bool, fresh_tests: bool = False) -> None:
    if WORK.exists() and not keep:
        shutil.rmtree(WORK)
    if keep:
        changed = [m.short for m in modules if (WORK / 'src' / 'quad_psmc' / m.rel).is_file()
                   and (WORK / 'src' / 'quad_psmc' / m.rel).read_bytes() != m.path.read_bytes()]
        if changed:
            sys.exit(f'mutation: the source of {", ".join(changed)} changed since the kept run; its mutants '
                     'would be the old code\'s: run without --keep / --retest-survivors')
    if fresh_tests and (WORK / 'test').exists():
        shutil.rmtree(WORK / 'test')          # the tests are never mutated: take today's
        shutil.copytree(ROOT / 'test', WORK / 'test', ignore=shutil.ignore_patterns('__pycache__'))
    (WORK / 'src').mkdir(parents=True, exist_ok=True)
    if not keep or not (WORK / 'src' / 'quad_psmc').exists():
        shutil.copytree(PKG, WORK / 'src' / 'quad_psmc', ignore=shutil.ignore_patterns('__pycache__'),
                        dirs_exist_ok=True)
        shutil.copytree(ROOT / 'test', WORK / 'test', ignore=shutil.ignore_patterns('__pycache__'),
                        dirs_exist_ok=True)
    shutil.copy2(ROOT / 'pytest.ini', WORK / 'pytest.ini')

    def lst(items):
        return '\n' + '\n'.join(f'    {i}' for i in items)
    cfg = ['[mutmut]', 'source_paths = src/quad_psmc',
           'only_mutate =' + lst(f'src/quad_psmc/{m.rel.as_posix()}' for m in modules),
           'also_copy =' + lst(['pytest.ini']),
           'pytest_add_cli_args_test_selection =' + lst([*TESTS, '-k', DESELECT]),
           'pytest_add_cli_args =' + lst(['-p', 'no:cacheprovider', '-o', 'addopts=', '--timeout=120']),
           'do_not_mutate_patterns =' + lst(DO_NOT_MUTATE),
           'timeout_multiplier = 5.0', 'timeout_constant = 5.0', 'use_git_change_detection = false']
    (WORK / 'setup.cfg').write_text('\n'.join(cfg) + '\n')


def run_mutmut(modules: list[Module], jobs: int) -> int:
    env = dict(os.environ)
    # the package must come from mutmut's copy only: drop every path that holds the original
    env['PYTHONPATH'] = os.pathsep.join(p for p in env.get('PYTHONPATH', '').split(os.pathsep)
                                        if p and not (Path(p) / 'quad_psmc').exists())
    env.setdefault('QUAD_PSMC_CONFIG_DIR', str(ROOT / 'config'))
    env.setdefault('QUAD_PSMC_CACHE_DIR', str(ROOT / '.cache' / 'quad_psmc'))
    env['MPLBACKEND'] = 'Agg'
    patterns = [p for m in modules for p in m.patterns]
    log = WORK / 'mutmut.log'
    cmd = [sys.executable, '-m', 'mutmut', 'run', '--max-children', str(jobs), *patterns]
    print(f'[mutation] mutmut over {", ".join(m.short for m in modules)} ({len(patterns)} functions, '
          f'{jobs} workers); log: {log.relative_to(ROOT)}', flush=True)
    with log.open('w') as fh:
        return subprocess.run(cmd, cwd=WORK, env=env, stdout=fh, stderr=subprocess.STDOUT).returncode


AUTO_BEGIN, AUTO_END = '<!-- equivalents:rules begin -->', '<!-- equivalents:rules end -->'
RESULT_BEGIN, RESULT_END = '<!-- mutation:result begin -->', '<!-- mutation:result end -->'
#: equivalence rules: (name, one-line reason, test on the mutant's (removed, added) source lines
#: and its name)
_DTYPE = re.compile(r',\s*(dtype\s*=\s*)?(float|None)?\s*\)')


def _dtype_only(removed: str, added: str, short: str = '') -> bool:
    """The mutant only drops ``float`` (``dtype=float``) from np.asarray/np.array, or makes it None."""
    return ('np.asarray(' in removed or 'np.array(' in removed) and removed != added and \
        _DTYPE.sub(')', removed) == _DTYPE.sub(')', added)


_CASADI_NAME = re.compile(r"(ca\.(?:SX|MX)\.sym|ca\.Function)\('[^']*'")
#: modules whose CasADi Functions are evaluated, never stored, compiled or looked up by name
CASADI_EVALUATED_ONLY = {'dynamics', 'flatness'}


def _casadi_name_only(removed: str, added: str, short: str = '') -> bool:
    """The mutant only changes the name string of a CasADi symbol, or of a Function in a module
    whose Functions are only evaluated (the solver modules look compiled Functions up by name)."""
    if removed == added or not _CASADI_NAME.search(removed):
        return False
    if 'ca.Function(' in removed and short.split('.', 1)[0] not in CASADI_EVALUATED_ONLY:
        return False
    return _CASADI_NAME.sub(r"\1(''", removed) == _CASADI_NAME.sub(r"\1(''", added)


RULES = [('dtype', 'the dtype=float conversion of numeric input: without it an int input is promoted by the '
          'float arithmetic that follows and a float input is unchanged, so every value is the same',
          _dtype_only),
         ('casadi-name', 'the name of a CasADi symbol or Function is a label for printing and code '
          'generation; the expressions and their values do not depend on it', _casadi_name_only)]


@dataclass
class Listed:
    """One row of an equivalents table in docs/mutation.md."""
    line: int              # 0-based line in the file
    name: str              # the mutant's name when it was listed
    key: tuple[str, str]   # (function, change column)
    hand: bool             # hand-classified (above the generated rules section)
    matched: str = ''      # the surviving mutant it stands for in this report


def listed_rows() -> list[Listed]:
    """The listed equivalents. mutmut renumbers the mutants of a function whenever the function
    changes, so a row is matched by its function and change, not by its number; a row stands for
    one mutant (the same line may be mutated the same way twice in a function: two rows)."""
    rows = []
    if DOC.is_file():
        lines = DOC.read_text().splitlines()
        in_rules = False
        for i, line in enumerate(lines):
            in_rules = (in_rules or AUTO_BEGIN in line) and AUTO_END not in line
            m = re.match(r'\|\s*`([\w.\u01c1]+)__mutmut_\d+`\s*\|\s*(.*?)\s*\|(?:[^|]|\\\|)*\|\s*$', line)
            if m:
                rows.append(Listed(i, line.split('`')[1], (m.group(1), m.group(2)), not in_rules))
    return rows


def match_listed(rows: list[Listed], short: str, key: tuple[str, str]) -> Listed | None:
    """The unmatched row for this surviving mutant: its own name first, else the first with its key."""
    free = [r for r in rows if not r.matched and r.key == key]
    row = next((r for r in free if r.name == short), free[0] if free else None)
    if row is not None:
        row.matched = short
    return row


def _change(removed: str, added: str) -> str:
    return f'`{removed}` -> `{added}`'.replace('|', '\\|')


def rename_listed(rows: list[Listed]) -> None:
    """Give the matched rows whose mutant was renumbered its current name (line by line, so an old
    number that is another mutant's new one is never renamed twice)."""
    lines = DOC.read_text().splitlines(keepends=True)
    for r in rows:
        if r.matched and r.matched != r.name:
            lines[r.line] = lines[r.line].replace(f'| `{r.name}` |', f'| `{r.matched}` |', 1)
    DOC.write_text(''.join(lines))


def mutant_diff(key: str) -> tuple[str, str]:
    """(removed, added) source of a mutant, each joined to one line."""
    out = subprocess.run([sys.executable, '-m', 'mutmut', 'show', key], cwd=WORK, capture_output=True,
                         text=True).stdout
    lines = [ln for ln in out.splitlines() if not ln.startswith(('+++', '---'))]
    removed = ' '.join(ln[1:].strip() for ln in lines if ln.startswith('-'))
    added = ' '.join(ln[1:].strip() for ln in lines if ln.startswith('+'))
    return removed, added


def _replace_section(begin: str, end: str, lines: list[str]) -> None:
    text = DOC.read_text()
    if begin not in text or end not in text:
        sys.exit(f'mutation: {DOC.relative_to(ROOT)} has no {begin} ... {end} section')
    head, rest = text.split(begin, 1)
    _, tail = rest.split(end, 1)
    DOC.write_text(head + begin + '\n' + '\n'.join(lines) + '\n' + end + tail)


def write_rule_equivalents(rows: list[tuple[str, str, str, str]]) -> None:
    """Rewrite the generated list of docs/mutation.md: (mutant, removed, added, rule) rows."""
    reasons = {name: reason for name, reason, _ in RULES}
    table = ['| mutant | change | reason |', '| --- | --- | --- |']
    for name, removed, added, rule in sorted(rows):
        change = _change(removed, added)
        table.append(f'| `{name}` | {change} | {rule}: {reasons[rule]} |')
    _replace_section(AUTO_BEGIN, AUTO_END, table)


def _floor1(x: float) -> float:
    """Down to one decimal: 4325 of 4326 shows as 99.9 %, never as 100.0 %."""
    return math.floor(x * 10) / 10 if math.isfinite(x) else x


def write_result(rows, tot: dict, total: float, summary: str) -> None:
    """Rewrite the result table of docs/mutation.md from this report (never typed by hand)."""
    def pct(x):
        return f'{_floor1(x):.1f} %'
    table = ['| module | mutants | killed | survived | equivalent | score | raw (killed / mutants) |',
             '| --- | --- | --- | --- | --- | --- | --- |']
    for name, n, k, sv, e, score in rows:
        table.append(f'| {name} | {n} | {k} | {sv} | {e} | {pct(score)} | {pct(100.0 * k / n) if n else "-"} |')
    raw = 100.0 * tot['killed'] / tot['n'] if tot['n'] else float('nan')
    table.append(f"| **total** | **{tot['n']}** | **{tot['killed']}** | **{tot['survived']}** | "
                 f"**{tot['equivalent']}** | **{pct(total)}** | **{pct(raw)}** |")
    _replace_section(RESULT_BEGIN, RESULT_END, [summary, '', *table])


def results(modules: list[Module]) -> dict:
    out = {}
    for m in modules:
        meta = WORK / 'mutants' / 'src' / 'quad_psmc' / (m.rel.as_posix() + '.meta')
        data = json.loads(meta.read_text()) if meta.is_file() else {'exit_code_by_key': {}, 'durations_by_key': {}}
        prefixes = tuple(f'{m.dotted}.{mangled(f)}__mutmut_' for f in m.functions)
        codes = {k: v for k, v in data['exit_code_by_key'].items() if k.startswith(prefixes)}
        out[m.short] = (codes, data.get('durations_by_key', {}))
    return out


def report(modules: list[Module], res: dict, show: bool, write: bool, run_info: str = '') -> int:
    listed = listed_rows()
    rows, survivors, unchecked, by_rule = [], [], [], []
    tot = {'n': 0, 'killed': 0, 'survived': 0, 'equivalent': 0}
    slowest = (0.0, '')
    for m in modules:
        codes, durations = res[m.short]
        n = killed = survived = equiv = 0
        for key, code in sorted(codes.items()):
            short = m.short_key(key)
            n += 1
            dead = code in KILLED or code in TIMEOUT or code in CRASHED
            d = durations.get(key, 0.0) or 0.0
            if d > slowest[0] and code not in TIMEOUT:     # a timeout is cut by mutmut's CPU limit
                slowest = (d, short)
            if code is None:
                unchecked.append(short)
                continue
            if dead:
                killed += 1
                continue
            removed, added = mutant_diff(key)
            row = match_listed(listed, short, (short.rsplit('__mutmut_', 1)[0], _change(removed, added)))
            rule = next((name for name, _, test in RULES if test(removed, added, short)), None)
            if rule is not None:
                by_rule.append((short, removed, added, rule))
            if row is not None or (write and rule is not None):
                equiv += 1
            else:
                survived += 1
                why = 'no tests' if code in NO_TESTS else f'exit {code}'
                survivors.append((short, why + (f', matches rule {rule!r}: run with --write-equivalents'
                                                if rule else ''), removed, added))
        denom = n - equiv
        rows.append((m.dotted.removeprefix('quad_psmc.'), n, killed, survived, equiv,
                     100.0 * killed / denom if denom else float('nan')))
        for k, v in (('n', n), ('killed', killed), ('survived', survived), ('equivalent', equiv)):
            tot[k] += v
    # hand-listed equivalents of these modules that no surviving mutant matches: killed now, or gone
    shorts = {m.short for m in modules if res[m.short][0]}
    stale = sorted(r.name for r in listed if r.hand and not r.matched and r.name.split('.', 1)[0] in shorts)
    renamed = sum(1 for r in listed if r.matched and r.matched != r.name)
    if renamed:
        print(f'[mutation] {renamed} listed equivalents renumbered by mutmut'
              + (f' (renamed in {DOC.relative_to(ROOT)})' if write else ' (run with --write-equivalents)'))
    if write:
        rename_listed(listed)
        write_rule_equivalents(by_rule)
        print(f'[mutation] wrote {len(by_rule)} rule-equivalent mutants to {DOC.relative_to(ROOT)}')
    print(f'\n{"module":<26}{"mutants":>8}{"killed":>8}{"survived":>9}{"equiv":>7}{"score":>8}')
    for name, n, k, sv, e, score in rows:
        print(f'{name:<26}{n:>8}{k:>8}{sv:>9}{e:>7}{_floor1(score):>7.1f}%')
    denom = tot['n'] - tot['equivalent']
    total = 100.0 * tot['killed'] / denom if denom else float('nan')
    print(f'{"total":<26}{tot["n"]:>8}{tot["killed"]:>8}{tot["survived"]:>9}{tot["equivalent"]:>7}{_floor1(total):>7.1f}%')
    n_timeout = sum(1 for codes, _ in res.values() for c in codes.values() if c in TIMEOUT)
    summary = (f'score {_floor1(total):.1f} % (killed / (mutants - equivalent)); slowest mutant run '
               f'{slowest[0]:.1f} s ({slowest[1]}); {n_timeout} killed by a timeout')
    print(f'[mutation] {summary}')
    if write and not unchecked and len(modules) == len(DEFAULT) and {m.short for m in modules} == \
            {Module(n).short for n in DEFAULT}:
        write_result(rows, tot, total, f'{run_info}; {summary}.' if run_info else f'{summary}.')
        print(f'[mutation] wrote the result table to {DOC.relative_to(ROOT)}')
    elif write:
        print('[mutation] result table not written: only a complete run of the default modules replaces it')
    if unchecked:
        print(f'[mutation] {len(unchecked)} mutants not checked (interrupted run?): {", ".join(unchecked[:10])}')
    if stale:
        print(f'[mutation] listed as equivalent but killed now (remove from {DOC.relative_to(ROOT)}): '
              + ', '.join(stale))
    if survivors:
        print(f'[mutation] {len(survivors)} surviving mutants (kill them with a test or list them as equivalent):')
        for short, why, removed, added in survivors:
            print(f'  {short}  ({why})')
            if show:
                print(f'      - {removed}\n      + {added}')
    return 1 if survivors else 0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog='mutation.sh', description=__doc__.split('\n\n')[0])
    ap.add_argument('modules', nargs='*', metavar='MODULE', help=f'default: {" ".join(DEFAULT)}')
    ap.add_argument('--jobs', type=int, default=int(os.environ.get('MUTATION_JOBS', '2')),
                    help='parallel mutant workers (default 2, or $MUTATION_JOBS)')
    ap.add_argument('--keep', action='store_true', help='reuse .mutation/ (mutmut re-runs only what changed)')
    ap.add_argument('--retest-survivors', action='store_true',
                    help='keep the last run and check its surviving mutants again against the current tests')
    ap.add_argument('--show', action='store_true', help='print the diff of every surviving mutant')
    ap.add_argument('--report-only', action='store_true', help='no run: the report of the last run')
    ap.add_argument('--write-equivalents', action='store_true',
                    help='write to docs/mutation.md the surviving mutants that match an equivalence rule and, '
                         'after a complete run of the default modules, the result table')
    args = ap.parse_args(argv)
    modules = [Module(n) for n in (args.modules or DEFAULT)]
    t0 = time.monotonic()
    if not args.report_only:
        if args.retest_survivors:
            print(f'[mutation] {retest_survivors(modules)} surviving mutants to check again', flush=True)
        prepare(modules, args.keep or args.retest_survivors, fresh_tests=args.retest_survivors)
        rc = run_mutmut(modules, args.jobs)
        line = (f"`tools/mutation.sh {' '.join(argv if argv is not None else sys.argv[1:])}`".replace(' `', '`')
                + f" on {time.strftime('%Y-%m-%d')}, {args.jobs} workers, {time.monotonic() - t0:.0f} s on a "
                f"{os.cpu_count()}-core machine")
        info_file = WORK / 'run-info.txt'
        before = info_file.read_text().strip() if args.retest_survivors and info_file.is_file() else ''
        info_file.write_text((f'{before}, then {line}' if before else line) + '\n')
        if rc != 0:
            tail = (WORK / 'mutmut.log').read_text(errors='replace').splitlines()[-15:]
            print(f'[mutation] mutmut failed (exit {rc}); the end of its log:')
            print('  ' + '\n  '.join(tail))
            return 2
    info = (WORK / 'run-info.txt').read_text().strip() if (WORK / 'run-info.txt').is_file() else ''
    rc = report(modules, results(modules), args.show, args.write_equivalents, info)
    print(f'[mutation] {time.monotonic() - t0:.0f} s')
    return rc


if __name__ == '__main__':
    sys.exit(main())
