"""A tumbling run flies the same in the graph and in process: the controller node and the
in-process loop take the same control step (core/step.py), rescue included."""
import json
from pathlib import Path

import numpy as np
import pytest
from conftest import run_scenario
import yaml

from quad_psmc.io.inproc import run_in_process
from quad_psmc.io.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[1]
pytestmark = pytest.mark.ros


def test_tumbling_case_rescues_identically_in_graph_and_in_process(tmp_path):
    # Table 2's PSMC cannot hold case 1's start (35 deg pitch): the vehicle tumbles after ~0.6 s,
    # the optimiser is no longer handed the state and the saturated DSMC rescue flies instead.
    base = yaml.safe_load((ROOT / 'config' / 'scenarios' / 'case1_figure8.yaml').read_text())
    base['duration'] = 2.0
    scen = tmp_path / 'case1_short.yaml'
    scen.write_text(yaml.safe_dump(base))
    r = run_scenario(scen, 'psmc', tmp_path / 'run', '--gain-set', 'paper')
    assert r.returncode == 0, r.stderr + r.stdout
    graph = json.loads((tmp_path / 'run' / 'metrics.json').read_text())
    sim = run_in_process(load_scenario(str(scen)), 'psmc', 'paper')
    assert sim.rescues >= 10                       # the case does tumble and is rescued
    assert graph['rescues'] == sim.rescues          # the same steps are rescued
    err = sim.position_error()
    assert graph['max_position_error_m'] == pytest.approx(float(err.max()), rel=1e-6, abs=1e-9)
    assert graph['prmse_cm'] == pytest.approx(sim.prmse_cm(), rel=1e-6, abs=1e-9)
    assert np.isfinite(err).all()
