"""Helpers shared by the test files."""
from __future__ import annotations

import os
import subprocess
from pathlib import Path

from quad_psmc.io.config import gain_set


def tuned(mode: str, **overrides) -> dict:
    """The tuned gain set of ``mode`` (config/controllers/tuned.yaml) with ``overrides`` on top:
    the laws take whole gain dicts, so a test that changes one gain starts from this."""
    return {**gain_set('tuned', mode), **overrides}


ROOT = Path(__file__).resolve().parents[1]
RUN_SCENARIO = ROOT / 'scripts' / 'run_scenario.sh'


def run_scenario(scenario, mode, out, *extra, timeout=300, env=None):
    """``scripts/run_scenario.sh SCENARIO MODE --out OUT EXTRA...`` to its end (a CompletedProcess)."""
    return subprocess.run([str(RUN_SCENARIO), str(scenario), mode, '--out', str(out), *extra],
                          capture_output=True, text=True, timeout=timeout, env=env or os.environ.copy())


def start_scenario(scenario, mode, out, *extra, env=None):
    """The same run started in the background, in its own session (so a test can signal the group)."""
    return subprocess.Popen([str(RUN_SCENARIO), str(scenario), mode, '--out', str(out), *extra],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True,
                            env=env or os.environ.copy())
