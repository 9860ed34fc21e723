"""The package on its own: a workspace built from src/ and config/ alone (no scripts/ folder, not
this checkout's install/) runs a graph campaign from another folder."""
import csv
import os
import shutil
import subprocess
from pathlib import Path

import pytest
import yaml

ROOT = Path(__file__).resolve().parents[1]
pytestmark = pytest.mark.ros


def _env_without_this_workspace() -> dict:
    """The shell's environment less this checkout's workspace (its install/ and config/)."""
    env = {k: v for k, v in os.environ.items() if k not in ('QUAD_PSMC_CONFIG_DIR', 'ROS_DOMAIN_ID',
                                                             'COLCON_PREFIX_PATH')}
    for key in ('AMENT_PREFIX_PATH', 'PYTHONPATH', 'CMAKE_PREFIX_PATH', 'PATH', 'LD_LIBRARY_PATH'):
        parts = [p for p in env.get(key, '').split(os.pathsep) if p and not p.startswith(str(ROOT / 'install'))
                 and not p.startswith(str(ROOT / 'src'))]
        env[key] = os.pathsep.join(parts)
    return env


def test_graph_engine_runs_from_a_built_workspace_without_scripts(tmp_path):
    ws = tmp_path / 'ws'
    shutil.copytree(ROOT / 'src', ws / 'src', ignore=shutil.ignore_patterns('__pycache__', '*.egg-info'))
    shutil.copytree(ROOT / 'config', ws / 'config')
    env = _env_without_this_workspace()
    r = subprocess.run(['colcon', 'build', '--event-handlers', 'console_cohesion-', 'summary-'], cwd=ws, env=env,
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    assert not (ws / 'scripts').exists() and not list(ws.rglob('run_scenario.sh'))
    scen = tmp_path / 'short.yaml'
    scen.write_text(yaml.safe_dump({'description': 'install test', 'duration': 2.0, 'seed': 0,
                                    'trajectory': {'kind': 'helix'}}))
    elsewhere = tmp_path / 'elsewhere'
    elsewhere.mkdir()
    script = (f'source {ws}/install/local_setup.bash && '
              'python -c "import quad_psmc, sys; print(quad_psmc.__file__)" && '
              f'python -m quad_psmc.cli.campaign --engine graph --scenarios {scen} --modes dsmc --seeds 0 '
              f'--out {tmp_path / "c"}')
    r = subprocess.run(['bash', '-c', script], cwd=elsewhere, env=env, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stdout + r.stderr
    assert r.stdout.splitlines()[0].startswith(str(ws / 'install')), r.stdout   # the copy, not this checkout
    with open(tmp_path / 'c' / 'runs.csv') as f:
        (row,) = list(csv.DictReader(f))
    assert row['status'] == 'finished' and row['engine'] == 'graph', row
    (run,) = list((tmp_path / 'c' / 'runs').iterdir())
    meta = yaml.safe_load((run / 'bag' / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    counts = {t['topic_metadata']['name']: t['message_count'] for t in meta['topics_with_message_count']}
    assert counts['/quad/pose'] == counts['/quad/cmd'] == 200       # every step of the 2 s run
    assert float(row['prmse_cm']) < 1.0
