"""Suite-wide settings: Hypothesis profile (small and deterministic) and per-test timeouts.

Hypothesis: ``derandomize=True`` draws the same examples on every run (a failure reproduces
without a database), ``database=None`` leaves no ``.hypothesis/`` folder behind, and the example
counts stay small so the property tests cost seconds. ``HYPOTHESIS_PROFILE=thorough`` runs 20x
more examples (still derandomized) for a deeper look by hand.

Timeouts (pytest-timeout): pytest.ini sets the default for every test; a graph test (``-m ros``)
that carries no explicit ``@pytest.mark.timeout`` gets ``ROS_TIMEOUT_S`` instead, because one
of them starts a whole node graph and flies a scenario.

Shared helpers: ``tuned(mode, **overrides)`` (a whole gain dict for a law), ``run_scenario`` and
``start_scenario`` (scripts/run_scenario.sh to its end, or in the background).
"""
from __future__ import annotations

import os
import subprocess
from pathlib import Path

import pytest
from hypothesis import HealthCheck, settings

from quad_psmc.io.config import gain_set

#: per-test limit (s) of a ``-m ros`` graph test without its own timeout marker
ROS_TIMEOUT_S = 900

settings.register_profile('quad_psmc', max_examples=25, derandomize=True, database=None, deadline=None,
                          print_blob=False, suppress_health_check=[HealthCheck.too_slow])
settings.register_profile('thorough', parent=settings.get_profile('quad_psmc'), max_examples=500)
settings.load_profile(os.environ.get('HYPOTHESIS_PROFILE', 'quad_psmc'))


def pytest_collection_modifyitems(config, items):
    for item in items:
        if item.get_closest_marker('ros') is not None and item.get_closest_marker('timeout') is None:
            item.add_marker(pytest.mark.timeout(ROS_TIMEOUT_S))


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


@pytest.fixture(autouse=True, scope='session')
def _fresh_model_caches():
    """Memoised model matrices are rebuilt in every session: a mutation run forks each mutant's
    session from a process that already holds them (computed by the unmutated code)."""
    from quad_psmc.core.wind import dryden
    dryden._discrete.cache_clear()
