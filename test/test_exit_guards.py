"""A node that hangs in rclpy's clean-up after its run: the node's own guard and the runner's.

rclpy's ``destroy_node`` was seen to spin for ever after a run whose bag was already closed,
holding the GIL. These tests make a clean-up hang the same way (a C call that keeps the GIL) and
check that the process still ends, and that the graph runner counts a run whose plant closed its
files once the bag is closed, and only then.
"""
from __future__ import annotations

import os
import shutil
import subprocess
import sys
import textwrap
import time

import pytest

from quad_psmc.cli import graph_run
from quad_psmc.cli.graph_run import Graph, claim_domain

HANGING_NODE = textwrap.dedent('''
    import ctypes, sys
    from rclpy.node import Node
    from quad_psmc.ros import node_main
    node_main.CLEANUP_LIMIT_S = 1.0

    class Hangs(Node):
        exit_code = 0
        delivered = True
        def __init__(self):
            super().__init__('hangs')
        def run(self, executor):
            pass
        def close(self):
            print('files closed', flush=True)
        def destroy_node(self):
            ctypes.PyDLL(None).sleep(60)   # in C, holding the GIL: no Python timer can run

    sys.exit(node_main.run_node(Hangs, 'hangs'))
''')


def test_a_clean_up_that_holds_the_gil_still_ends_the_node():
    domain, lock = claim_domain()
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    try:
        t0 = time.monotonic()
        p = subprocess.run([sys.executable, '-c', HANGING_NODE], capture_output=True, text=True,
                           timeout=30, env=env)
        took = time.monotonic() - t0
    finally:
        if lock is not None:
            shutil.rmtree(lock, ignore_errors=True)
    assert p.stdout.strip() == 'files closed'          # the node's files first
    assert p.returncode == 1, p.stderr
    assert took < 20.0                                  # 1 s guard (+ start), not the 60 s hang
    assert 'Timeout' in p.stderr and 'destroy_node' in p.stderr   # where it hung, in its log


def _graph(tmp_path, state: str, recorder: str) -> tuple[Graph, subprocess.Popen, subprocess.Popen | None]:
    """A graph whose 'plant' is a process that never ends, its heartbeat saying ``state``, and a
    recorder that has exited 0 ('done'), still runs ('running') or was never started ('none')."""
    (tmp_path / 'logs').mkdir()
    (tmp_path / 'logs' / 'plant.heartbeat').write_text(f'{time.time():.3f} 2999 0.01 30 {state} 0\n')
    g = Graph(tmp_path, [], say=lambda line: g.lines.append(line))
    g.lines = []
    # the plant: a process that ignores SIGUSR1 (the stack dump the runner asks for first)
    plant = subprocess.Popen(['python3', '-c', 'import signal, time; signal.signal(signal.SIGUSR1, signal.SIG_IGN); '
                              'time.sleep(60)'])
    time.sleep(0.3)    # its handler is set
    g.pids['plant'] = plant.pid
    rec = None
    if recorder != 'none':
        rec = subprocess.Popen(['true'] if recorder == 'done' else ['sleep', '60'])
        g.pids['recorder'] = rec.pid
        if recorder == 'done':
            rec.wait()
            g.codes['recorder'] = 0
    return g, plant, rec


def _finish(*procs):
    for p in procs:
        if p is not None and p.poll() is None:
            p.kill()
            p.wait()


@pytest.mark.parametrize('recorder', ['done', 'none'])
def test_the_runner_stops_a_plant_lingering_after_its_files_and_the_bag_closed(tmp_path, monkeypatch, recorder):
    monkeypatch.setattr(graph_run, 'CLOSED_S', 0.5)
    g, plant, rec = _graph(tmp_path, 'closed', recorder)
    try:
        t0 = time.monotonic()
        assert g.wait() == 0                          # the run counts
        assert time.monotonic() - t0 < 5.0
        assert g.codes['plant'] == 128 + 9 and g.killed     # killed: stop() cleans its shared memory
        assert any('clean-up did not end' in line for line in g.lines)
    finally:
        _finish(plant, rec)


@pytest.mark.parametrize('state, recorder', [('ended', 'done'), ('closed', 'running')])
def test_the_runner_does_not_count_a_plant_before_its_files_or_the_bag_closed(tmp_path, monkeypatch,
                                                                              state, recorder):
    # a plant still in its run's end (files open) or a recorder still writing: the run is not
    # complete, so the plant is not killed and the run fails once the heartbeat is too old
    monkeypatch.setattr(graph_run, 'CLOSED_S', 0.2)
    monkeypatch.setattr(graph_run, 'EXIT_S', 1.5)
    g, plant, rec = _graph(tmp_path, state, recorder)
    try:
        assert g.wait() == 1
        assert any('plant unresponsive' in line for line in g.lines)
        assert not any('clean-up did not end' in line for line in g.lines)
    finally:
        _finish(plant, rec)
