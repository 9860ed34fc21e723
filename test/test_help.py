"""Help that is true: every command's --help lists the modes, scenarios and gain sets this build
has, read from the registries (controllers.MODES, config/scenarios/, config/controllers/), so a
new mode or scenario shows up without editing any help text."""
from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from quad_psmc.cli import analyze as analyze_cli
from quad_psmc.cli import registry
from quad_psmc.cli import scenario as scenario_cli
from quad_psmc.controllers import MODES
from quad_psmc.io.scenario import scenario_names

ROOT = Path(__file__).resolve().parents[1]
SCRIPTS = ('run_scenario.sh', 'demo.sh')
#: makes every Python process of a subprocess see one more mode and one more scenario
SITECUSTOMIZE = """\
import quad_psmc.controllers as c
import quad_psmc.io.scenario as s
c.MODES['fakemode'] = ('quad_psmc.controllers.dsmc', 'DSMC')
_names = s.scenario_names
s.scenario_names = lambda: _names() + ['zz_fake_scenario']
"""


def words(text):
    return set(re.findall(r'[\w.]+', text))


def script_help(name, env=None):
    r = subprocess.run([str(ROOT / 'scripts' / name), '--help'], capture_output=True, text=True, timeout=60,
                       env=env)
    assert r.returncode == 0, r.stderr
    return r.stdout


@pytest.mark.parametrize('name', SCRIPTS)
def test_script_help_lists_the_registries(name):
    text = script_help(name)
    assert set(MODES) <= words(text), text
    assert set(scenario_names()) <= words(text), text
    assert 'set -eo pipefail' not in text and 'usage: scripts/' in text
    assert max(len(ln) for ln in text.splitlines()) <= 100


@pytest.mark.parametrize('name', SCRIPTS)
def test_a_new_mode_and_scenario_show_up_in_script_help(name, tmp_path):
    (tmp_path / 'sitecustomize.py').write_text(SITECUSTOMIZE)
    env = dict(os.environ, PYTHONPATH=f"{tmp_path}{os.pathsep}{os.environ.get('PYTHONPATH', '')}")
    text = script_help(name, env)
    assert 'fakemode' in words(text)
    assert 'zz_fake_scenario' in words(text)


def test_python_help_follows_the_registry(monkeypatch, capsys):
    monkeypatch.setitem(MODES, 'fakemode', ('quad_psmc.controllers.dsmc', 'DSMC'))
    assert registry.main(['modes', 'scenarios', '--sep', ',']) == 0
    modes, scen = capsys.readouterr().out.splitlines()
    assert modes.split(',') == list(MODES) and scen.split(',') == scenario_names()
    for argv in (['--help'], ['prepare', '--help']):
        with pytest.raises(SystemExit) as e:
            scenario_cli.main(argv)
        assert e.value.code == 0
        out = capsys.readouterr().out
        assert 'fakemode' in out and 'case2_square_wind' in out, out


def test_analyze_help_names_every_option(capsys):
    with pytest.raises(SystemExit):
        analyze_cli.main(['--help'])
    out = capsys.readouterr().out
    for opt in ('--format', '--wide', '--width', '--json', '--csv', '--window', '--plot', '--claims', '--quiet'):
        assert opt in out
    for fmt in analyze_cli.FORMATS:
        assert fmt in out


def test_help_commands_run_as_commands():
    for argv in (['-m', 'quad_psmc.cli.scenario', '--help'], ['-m', 'quad_psmc.cli.analyze', '--help'],
                 ['-m', 'quad_psmc.cli.progress', 'watch', '--help'], ['-m', 'quad_psmc.cli.registry', 'modes']):
        r = subprocess.run([sys.executable, *argv], capture_output=True, text=True, timeout=60)
        assert r.returncode == 0 and r.stdout.strip(), (argv, r.stderr)


def test_every_environment_variable_the_code_reads_is_documented():
    """docs/environment.md lists every variable that the package, the scripts and the tools read."""
    doc = (ROOT / 'docs' / 'environment.md').read_text()
    used = set()
    for folder in ('src', 'scripts', 'tools'):
        for f in (ROOT / folder).rglob('*'):
            if f.suffix in ('.py', '.sh') or f.name in ('ros2',):
                used |= set(re.findall(r'\b(QUAD_PSMC_[A-Z_]+|GRAPH_[A-Z]+_S)\b', f.read_text(errors='replace')))
    assert used and not {v for v in used if f'`{v}`' not in doc}, sorted(v for v in used if f'`{v}`' not in doc)
