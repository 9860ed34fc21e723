"""The Foxglove layout of the live view, written to ``config/foxglove/quad_psmc.json``. No ROS.

Four areas: a 3-D panel (the flown path, the reference path, the pose and the body frame), the
position error, the four inputs against their eq. 28 bounds, and the wind. The file is the
Foxglove app's own layout format (``configById`` and a ``layout`` tree), which its Layouts menu
imports with "Import from file...". ``python -m quad_psmc.live.layout FILE`` writes it again;
a test checks that the shipped file is what this module makes and that every topic and field it
plots is one the live view serves.
"""
from __future__ import annotations

import json
import sys
from pathlib import Path

from quad_psmc.io import topics as T
from quad_psmc.live.view import BODY, BOUNDS_LOWER, BOUNDS_UPPER, PATH_FLOWN, PATH_REFERENCE, POSITION_ERROR, TF, \
    WORLD

LAYOUT_FILE = Path(__file__).resolve().parents[4] / 'config' / 'foxglove' / 'quad_psmc.json'

#: the command's four inputs: (label, field of /quad/cmd and of the bounds)
INPUTS = (('T [N]', 'wrench.force.z'), ('tau_x [N m]', 'wrench.torque.x'), ('tau_y [N m]', 'wrench.torque.y'),
          ('tau_z [N m]', 'wrench.torque.z'))


def _series(topic: str, field: str, label: str, color: str) -> dict:
    return {'value': f'{topic}.{field}', 'enabled': True, 'timestampMethod': 'headerStamp', 'label': label,
            'color': color}


def _plot(title: str, series: list[dict]) -> dict:
    return {'foxglovePanelTitle': title, 'paths': series, 'showLegend': True, 'legendDisplay': 'top',
            'isSynced': True, 'xAxisVal': 'timestamp', 'timeWindowMode': 'automatic'}


def _line(width: float, color: str) -> dict:
    return {'visible': True, 'type': 'line', 'lineWidth': width, 'gradient': [color, color]}


def _three_d() -> dict:
    return {'foxglovePanelTitle': '3-D: flown path (blue), reference (orange), body frame',
            'followTf': WORLD, 'followMode': 'follow-none',
            'cameraState': {'perspective': True, 'distance': 8.0, 'phi': 55.0, 'thetaOffset': 45.0,
                            'target': [0, 0, 0], 'targetOffset': [0, 0, 1], 'targetOrientation': [0, 0, 0, 1],
                            'fovy': 45, 'near': 0.01, 'far': 1000},
            'transforms': {f'frame:{BODY}': {'visible': True}, f'frame:{WORLD}': {'visible': True}},
            'topics': {PATH_FLOWN: _line(0.03, '#1f77b4ff'), PATH_REFERENCE: _line(0.02, '#ff7f0eff'),
                       T.POSE: {'visible': True, 'type': 'axis', 'axisScale': 0.4},
                       TF: {'visible': True}},
            'layers': {'grid': {'visible': True, 'layerId': 'foxglove.Grid', 'frameId': WORLD, 'size': 10,
                                'divisions': 10, 'order': 1}}}


def layout() -> dict:
    """The layout as a dict (the JSON file's content)."""
    xyz = (('x', '#1f77b4'), ('y', '#2ca02c'), ('z', '#d62728'))
    config = {
        '3D!path': _three_d(),
        'Plot!error': _plot('position error [m] (pose - reference)',
                            [_series(POSITION_ERROR, f'vector.{a}', f'e_{a}', c) for a, c in xyz]),
        'Plot!wind': _plot('wind gust [m/s]', [_series(T.WIND, f'twist.linear.{a}', f'w_{a}', c) for a, c in xyz]),
    }
    for k, (label, field) in enumerate(INPUTS):
        config[f'Plot!input{k}'] = _plot(f'{label}: command and eq. 28 bounds', [
            _series(T.CMD, field, 'command', '#1f77b4'),
            _series(BOUNDS_LOWER, field, 'lower bound', '#7f7f7f'),
            _series(BOUNDS_UPPER, field, 'upper bound', '#7f7f7f')])

    def split(direction, first, second, percent=50):
        return {'direction': direction, 'first': first, 'second': second, 'splitPercentage': percent}
    inputs = split('column', split('row', 'Plot!input0', 'Plot!input1'), split('row', 'Plot!input2', 'Plot!input3'))
    right = split('column', 'Plot!error', split('column', inputs, 'Plot!wind', 70), 30)
    return {'configById': config, 'globalVariables': {}, 'userNodes': {}, 'playbackConfig': {'speed': 1},
            'layout': split('row', '3D!path', right, 45)}


def layout_text() -> str:
    return json.dumps(layout(), indent=2) + '\n'


def plotted_fields(data: dict) -> list[tuple[str, str]]:
    """(topic, field path) of every plotted series of a layout dict."""
    out = []
    for cfg in data['configById'].values():
        for s in cfg.get('paths', []):
            topic, _, field = s['value'].partition('.')
            out.append((topic, field))
    return out


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    path = Path(argv[0]) if argv else LAYOUT_FILE
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(layout_text())
    print(f'wrote {path}', file=sys.stderr)
    return 0


if __name__ == '__main__':
    sys.exit(main())


__all__ = ['INPUTS', 'LAYOUT_FILE', 'layout', 'layout_text', 'main', 'plotted_fields']
