"""docs/model.md §7 metrics against hand computation, on arrays and on a tiny synthetic bag."""
import json
import math

import numpy as np
import pytest

from bagtools import pose, status, vec3, wrench, write_bag
from quad_psmc.io import topics as T
from quad_psmc.analysis.analyze import analyze_bag
from quad_psmc.cli.analyze import main as analyze_main
from quad_psmc.analysis.metrics import armse_deg, bound_violations, cee, cse, prmse_cm
from quad_psmc.core.model import QuadParams

P = QuadParams()
NS10 = 10_000_000
# three steps, hand-made
POS = [(0.0, 0.0, 0.0), (0.1, 0.0, 0.0), (0.0, 0.2, 0.0)]
REF = [(0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.1)]
EUL = [(0.0, 0.0, 0.0), (0.01, 0.0, 0.0), (0.0, 0.0, 0.02)]
ATT = [(0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)]
CMD = [(4.0, 0.0, 0.0, 0.0), (5.0, 0.1, 0.0, 0.0), (10.0, 0.0, -0.7, 0.06)]
MS = [0.5, 1.5, 1.0]


def test_array_metrics_by_hand():
    # errors^2 per step: 0, 0.01, 0.04 + 0.01 -> mean 0.02 -> 100 sqrt(0.02) cm
    assert prmse_cm(np.array(REF), np.array(POS)) == pytest.approx(100 * math.sqrt(0.06 / 3))
    # angle errors^2: 0, 1e-4, 4e-4 -> mean 5e-4/3
    assert armse_deg(np.array(ATT), np.array(EUL)) == pytest.approx(math.degrees(math.sqrt(5e-4 / 3)))
    assert cse(np.array(CMD)) == pytest.approx([16 + 25 + 100, 0.01, 0.49, 0.0036])
    assert cee(np.array(CMD)) == pytest.approx([1 + 25, 0.01 + 0.01, 0.49, 0.0036])
    v = bound_violations(np.array(CMD), P)
    assert v['count'] == [1, 0, 1, 1]        # T 10 > 9.3585, tau_y -0.7 < -0.5849, tau_z 0.06 > 0.0507
    assert v['any_steps'] == 1
    assert v['worst_excess'] == pytest.approx([10 - P.u_max[0], 0, 0.7 - P.u_max[2], 0.06 - P.u_max[3]])
    # angle wrap: 179 deg vs -179 deg is a 2 deg error
    assert armse_deg(np.radians([[0, 0, 179.0]]), np.radians([[0, 0, -179.0]])) == pytest.approx(2.0)


def _synthetic(tmp_path, storage='mcap', skip=()):
    msgs = []
    for k in range(3):
        ns = k * NS10
        msgs.append((T.POSE, ns, pose(ns, POS[k], EUL[k])))
        if T.REF_POSE not in skip:
            msgs.append((T.REF_POSE, ns, pose(ns, REF[k], (0.0, 0.0, 0.0))))
        msgs.append((T.ATT_REF, ns, vec3(ns, ATT[k])))
        msgs.append((T.CMD, ns, wrench(ns, CMD[k])))
        msgs.append((T.CTRL_STATUS, ns, status(ns, {'mode': 'dsmc', 'compute_time_ms': MS[k]})))
    return write_bag(tmp_path / f'bag_{storage}', msgs, storage)


@pytest.mark.parametrize('storage', ['mcap', 'sqlite3'])
def test_bag_metrics_by_hand(tmp_path, storage):
    m = analyze_bag(_synthetic(tmp_path, storage))
    assert m['steps'] == 3
    assert m['prmse_cm'] == pytest.approx(100 * math.sqrt(0.02))
    assert m['max_position_error_m'] == pytest.approx(math.sqrt(0.05))
    assert m['armse_deg'] == pytest.approx(math.degrees(math.sqrt(5e-4 / 3)))
    assert m['cse'] == pytest.approx([141, 0.01, 0.49, 0.0036])
    assert m['cee'] == pytest.approx([26, 0.02, 0.49, 0.0036])
    assert m['compute_time_ms']['mean'] == pytest.approx(1.0)
    assert m['compute_time_ms']['p50'] == pytest.approx(1.0)
    assert m['compute_time_ms']['max'] == pytest.approx(1.5)
    assert m['bound_violations_cmd']['count'] == [1, 0, 1, 1]
    assert m['mode'] == 'dsmc'


def test_missing_topic_skips_only_what_needs_it(tmp_path):
    m = analyze_bag(_synthetic(tmp_path, skip=(T.REF_POSE,)))
    assert 'prmse_cm' not in m and 'armse_deg' in m and 'cse' in m
    assert T.REF_POSE in m['skipped']['prmse_cm']


def test_cli_json_and_errors(tmp_path, capsys):
    bag = _synthetic(tmp_path)
    out = tmp_path / 'm.json'
    assert analyze_main([str(bag), '--json', str(out), '--quiet']) == 0
    assert json.loads(out.read_text())['prmse_cm'] == pytest.approx(100 * math.sqrt(0.02))
    assert analyze_main([str(tmp_path / 'nope')]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and 'no such bag' in err[0]
    broken = tmp_path / 'broken'
    broken.mkdir()
    (broken / 'metadata.yaml').write_text('rosbag2_bagfile_information: {version: 8}\n')
    assert analyze_main([str(broken)]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and 'unreadable bag' in err[0]
