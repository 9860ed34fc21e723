"""The README's command examples run: a test fails when one of them breaks.

Whatever README.md is there is read; the examples are found by a simple convention:

- in every ```bash block, a line that starts with ``./scripts/``, ``ros2 run quad_psmc`` or
  ``python -m quad_psmc`` is a command example (a trailing ``# comment`` is dropped);
- a block in which a command ends with ``&`` (nodes started by hand) runs as ONE bash script,
  every line of it (``export``, ``wait``, ``kill`` included), from the repository root;
- the other blocks run their command examples one by one, in order, in one scratch folder (a
  later command may read what an earlier one wrote, as in the README).

Rewrites, so the examples are quick and leave nothing in the repository: ``bags/`` and ``/tmp/``
go to the test's scratch folder; a shipped scenario given to run_scenario.sh or demo.sh becomes
a copy shortened to 2 s (disturbance windows scaled into it), run_scenario.sh gets ``--out`` in
the scratch folder with its default run name, demo.sh gets ``--out`` and (without a scenario) the
short copy of its default; ``duration:=X`` becomes 2 s; ``ROS_DOMAIN_ID=N`` one of the tests'
domains (150-159).

Skipped, with the reason: ``./scripts/test.sh`` (it runs this suite) and ``ros2 run quad_psmc
study`` other than ``--help`` (the whole study: about 1650 runs). Blocks that start a node graph
are marked ``ros``.
"""
from __future__ import annotations

import os
import re
import shlex
import signal
import subprocess
from dataclasses import dataclass, field
from pathlib import Path

import pytest
import yaml

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / 'README.md'
PREFIXES = ('./scripts/', 'ros2 run quad_psmc', 'python -m quad_psmc')
SKIP = {'./scripts/test.sh': 'runs this test suite itself',
        'ros2 run quad_psmc study': 'the whole study: about 1650 runs'}
GRAPH_NODES = ('plant', 'controller', 'trajectory', 'wind', 'recorder')
QUICK_S = 2.0


@dataclass
class Block:
    index: int
    lines: list[str]                   # every line of the block (comments dropped)
    commands: list[str] = field(default_factory=list)

    @property
    def by_hand(self) -> bool:
        return any(c.endswith('&') for c in self.commands)

    @property
    def starts_graph(self) -> bool:
        return any(starts_graph(c) for c in self.commands)


def strip_comment(line: str) -> str:
    """The line without a trailing ``# comment`` (a # outside quotes, after a space)."""
    quote = None
    for i, ch in enumerate(line):
        if quote:
            quote = None if ch == quote else quote
        elif ch in '\'"':
            quote = ch
        elif ch == '#' and (i == 0 or line[i - 1].isspace()):
            return line[:i].strip()
    return line.strip()


def blocks(text: str) -> list[Block]:
    out = []
    for i, m in enumerate(re.finditer(r'^```bash\n(.*?)^```', text, re.S | re.M)):
        lines = [strip_comment(ln) for ln in m.group(1).splitlines()]
        lines = [ln for ln in lines if ln]
        b = Block(i, lines, [ln for ln in lines if ln.startswith(PREFIXES)])
        if b.commands:
            out.append(b)
    return out


def is_help(cmd: str) -> bool:
    return bool(re.search(r'(^|\s)(-h|--help|--report-only)(\s|$)', cmd))


def skipped(cmd: str) -> str | None:
    for prefix, why in SKIP.items():
        if (cmd == prefix or cmd.startswith(prefix + ' ')) and not is_help(cmd):
            return why
    return None


def starts_graph(cmd: str) -> bool:
    if is_help(cmd) or skipped(cmd):
        return False
    if cmd.startswith(('./scripts/run_scenario.sh', './scripts/demo.sh')):
        return True
    return bool(re.match(rf"ros2 run quad_psmc ({'|'.join(GRAPH_NODES)})\b", cmd))


# --- rewrites --------------------------------------------------------------------------------------
def quick_scenario(name: str, tmp: Path) -> Path:
    """A copy of shipped scenario ``name`` that lasts QUICK_S seconds, its windows scaled into it."""
    raw = yaml.safe_load((ROOT / 'config' / 'scenarios' / f'{name}.yaml').read_text())
    f = QUICK_S / float(raw['duration'])
    raw['duration'] = QUICK_S
    w = raw.get('wind')
    if isinstance(w, dict) and 't_on' in w:
        w['t_on'], w['t_off'] = round(w['t_on'] * f, 3), round(w['t_off'] * f, 3)
        w['ramp_time'] = round(min(float(w.get('ramp_time', 1.0)), (w['t_off'] - w['t_on']) / 4), 3)
    for k in ('mass_window', 'du_window'):
        if k in (raw.get('uncertainty') or {}):
            raw['uncertainty'][k] = [round(x * f, 3) for x in raw['uncertainty'][k]]
    out = tmp / 'scenarios' / f'{name}.yaml'
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(yaml.safe_dump(raw, sort_keys=False))
    return out


def shipped() -> set[str]:
    return {f.stem for f in (ROOT / 'config' / 'scenarios').glob('*.yaml')}


def rewrite(cmd: str, tmp: Path, domain: int) -> str:
    cmd = re.sub(r'(?<![\w.])/tmp/', f'{tmp}/', cmd)
    cmd = re.sub(r'(?<![\w/.])bags/', f'{tmp}/bags/', cmd)
    cmd = re.sub(r'duration:=[0-9.]+', f'duration:={QUICK_S}', cmd)
    cmd = re.sub(r'ROS_DOMAIN_ID=\d+', f'ROS_DOMAIN_ID={domain}', cmd)
    if is_help(cmd):
        return cmd
    toks = shlex.split(cmd)
    if toks[0] not in ('./scripts/run_scenario.sh', './scripts/demo.sh'):
        return cmd
    if toks[0] == './scripts/run_scenario.sh':
        scen, mode = toks[1], toks[2]
        seed = toks[toks.index('--seed') + 1] if '--seed' in toks else '0'
        if scen in shipped():
            toks[1] = str(quick_scenario(scen, tmp))
        if '--out' not in toks:
            toks += ['--out', f'{tmp}/bags/{Path(scen).stem}-{mode}-{seed}']
    elif toks[0] == './scripts/demo.sh':
        scen = [t for t in toks[1:] if not t.startswith('-')] or ['case2_square_wind']
        toks = [toks[0], '--out', f'{tmp}/bags'] + [str(quick_scenario(s, tmp)) if s in shipped() else s
                                                     for s in scen]
    return shlex.join(toks)


# --- running ---------------------------------------------------------------------------------------
def env() -> dict:
    e = dict(os.environ)
    e.pop('ROS_DOMAIN_ID', None)            # run_scenario.sh claims its own
    e.setdefault('QUAD_PSMC_CACHE_DIR', str(ROOT / '.cache' / 'quad_psmc'))
    e['QUAD_PSMC_PROGRESS'] = '0'
    return e


def run_bash(script: str, cwd: Path, timeout: float) -> subprocess.CompletedProcess:
    p = subprocess.Popen(['bash', '-c', script], cwd=cwd, env=env(), stdout=subprocess.PIPE,
                         stderr=subprocess.STDOUT, text=True, start_new_session=True)
    try:
        out, _ = p.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        os.killpg(p.pid, signal.SIGINT)     # this test's own process group
        try:
            out, _ = p.communicate(timeout=20)
        except subprocess.TimeoutExpired:
            os.killpg(p.pid, signal.SIGKILL)
            out, _ = p.communicate()
        raise AssertionError(f'timed out after {timeout:g} s:\n{script}\n{out[-3000:]}') from None
    return subprocess.CompletedProcess(p.args, p.returncode, out, '')


PRELUDE = f'cd {shlex.quote(str(ROOT))} && source scripts/env.sh >/dev/null\n'


def check_demo_output(out: str):
    assert 'controller' in out and 'PRMSE' in out, out[-3000:]
    figs = re.findall(r'^\s+(/\S+\.png)$', out, re.M)
    assert figs and all(Path(f).is_file() for f in figs), figs
    assert max(len(ln) for ln in out.split('Figures:')[0].splitlines()[-12:]) <= 100


def run_block(b: Block, tmp: Path):
    domain = 150 + os.getpid() % 10
    if b.by_hand:
        lines = [ln for ln in b.lines if not ln.startswith('source scripts/env.sh')]
        script = PRELUDE + "set -e\ntrap 'kill $(jobs -p) 2>/dev/null || true' EXIT\n" + \
            '\n'.join(rewrite(ln, tmp, domain) for ln in lines) + '\n'
        r = run_bash(script, ROOT, 300)
        assert r.returncode == 0, f'README block {b.index} failed (exit {r.returncode}):\n{script}\n{r.stdout[-3000:]}'
        return
    for cmd in b.commands:
        if skipped(cmd):
            continue
        line = rewrite(cmd, tmp, domain)
        r = run_bash(PRELUDE + line, ROOT, 400)
        assert r.returncode == 0, f'README example failed (exit {r.returncode}): {cmd}\nran: {line}\n' \
                                  f'{r.stdout[-3000:]}'
        if cmd.startswith('./scripts/demo.sh') and not is_help(cmd):
            check_demo_output(r.stdout)


def _params():
    out = []
    for b in blocks(README.read_text()):
        marks = [pytest.mark.ros] if b.starts_graph else []
        out.append(pytest.param(b, id=f'block{b.index}-' + re.sub(r'\W+', '_', b.commands[0])[:40], marks=marks))
    return out


def test_readme_has_examples_and_says_what_is_skipped():
    bs = blocks(README.read_text())
    cmds = [c for b in bs for c in b.commands]
    assert len(cmds) >= 3, cmds
    runnable = [c for c in cmds if not skipped(c)]
    assert runnable, cmds
    for c in cmds:
        if skipped(c):
            print(f'skipped README example: {c} ({skipped(c)})')


@pytest.mark.parametrize('block', _params())
def test_readme_example_block_runs(block, tmp_path):
    run_block(block, tmp_path)


def test_the_rewrites(tmp_path):
    assert strip_comment('./scripts/demo.sh   # fly "case 2"') == './scripts/demo.sh'
    assert strip_comment('ros2 run quad_psmc plant -p "a:=[b]#c"') == 'ros2 run quad_psmc plant -p "a:=[b]#c"'
    t = str(tmp_path)
    r = rewrite('ros2 run quad_psmc analyze bags/*/bag /tmp/mybag', tmp_path, 151)
    assert r == f'ros2 run quad_psmc analyze {t}/bags/*/bag {t}/mybag'
    r = rewrite('./scripts/run_scenario.sh case2_square_wind dsmc --seed 1', tmp_path, 151)
    assert r.endswith(f'--seed 1 --out {t}/bags/case2_square_wind-dsmc-1') and f'{t}/scenarios/' in r
    assert yaml.safe_load((tmp_path / 'scenarios' / 'case2_square_wind.yaml').read_text())['duration'] == QUICK_S
    assert rewrite('export ROS_DOMAIN_ID=42', tmp_path, 153) == 'export ROS_DOMAIN_ID=153'
    assert rewrite('./scripts/run_scenario.sh --help', tmp_path, 1) == './scripts/run_scenario.sh --help'
    assert rewrite('./scripts/demo.sh', tmp_path, 1).startswith(f'./scripts/demo.sh --out {t}/bags {t}/scenarios/')
    assert starts_graph('ros2 run quad_psmc plant --ros-args') and not starts_graph('ros2 run quad_psmc analyze x')
    assert skipped('./scripts/test.sh') and not skipped('ros2 run quad_psmc study --help')
    assert skipped('ros2 run quad_psmc study --out docs/report') and not skipped('ros2 run quad_psmc studyx')
