"""The progress display (cli/progress.py): one live line on a terminal, occasional plain lines
otherwise, and the watcher that follows a plant heartbeat."""
from __future__ import annotations

import io
import os
import pty
import re
import subprocess
from pathlib import Path

import pytest

from quad_psmc.cli.progress import Progress, format_seconds, read_heartbeat, watch


ROOT = Path(__file__).resolve().parents[1]


class Clock:
    def __init__(self):
        self.t = 0.0

    def __call__(self):
        return self.t


class Tty(io.StringIO):
    def isatty(self):
        return True


def test_format_seconds():
    assert format_seconds(0) == '00:00' and format_seconds(75) == '01:15' and format_seconds(3725) == '1:02:05'
    assert format_seconds(float('nan')) == '--:--'


def test_tty_redraws_one_line_and_ends_it():
    out, clk = Tty(), Clock()
    p = Progress(50.0, 'case2/dsmc', 's', stream=out, clock=clk, rate_unit='x real time', value_format='.1f',
                 width=100)
    for k in range(1, 101):
        clk.t = k * 0.05
        p.update(k * 0.25)
    p.close()
    text = out.getvalue()
    assert text.endswith('\n') and text.count('\n') == 1          # one line, redrawn with \r
    frames = [f for f in text.strip('\n').split('\r') if f]
    assert 15 <= len(frames) <= 30                                  # every 0.2 s of 5 s, not every call
    assert all(len(f) <= 99 for f in frames)
    last = frames[-1]
    assert '25.0/50.0 s (50 %)' in last and 'ETA 00:05' in last and '5.0x real time' in last


def test_not_a_tty_prints_few_plain_lines():
    out, clk = io.StringIO(), Clock()
    p = Progress(50.0, 'run', 's', stream=out, clock=clk, interval=10.0, rate_unit='x real time',
                 value_format='.1f')
    for k in range(1, 251):            # 25 s of wall time, 50 s simulated
        clk.t = k * 0.1
        p.update(k * 0.2)
    p.close()
    lines = out.getvalue().splitlines()
    assert '\r' not in out.getvalue()
    assert 3 <= len(lines) <= 4, lines  # at the start, every 10 s, and the end once
    assert lines[-1].startswith('run: 50.0/50.0 s (100 %)') and 'done' in lines[-1] and '2.0x real time' in lines[-1]


def test_restart_measures_from_the_first_step():
    clk = Clock()
    p = Progress(10.0, stream=io.StringIO(), clock=clk, rate_unit='x')
    clk.t = 30.0                        # a long start-up
    p.restart()
    clk.t = 32.0
    p.update(4.0)
    assert abs(p.rate() - 2.0) < 1e-12 and abs(p.eta() - 3.0) < 1e-12


def test_campaign_style_use_still_works():
    """The API the campaign engine uses: total, label, unit, failures, note, message."""
    out, clk = io.StringIO(), Clock()
    p = Progress(4, 'campaign', 'runs', stream=out, interval=10.0, done_at_start=1, clock=clk)
    clk.t = 1.0
    p.update(2, failures=1, note='case2-dsmc')
    p.message('campaign: fault: x')
    p.update(4)
    p.close()
    lines = out.getvalue().splitlines()
    assert lines[0].startswith('campaign: 2/4 runs (50 %)') and 'failed: 1' in lines[0] and 'case2-dsmc' in lines[0]
    assert lines[1] == 'campaign: fault: x' and lines[-1].startswith('campaign: 4/4 runs (100 %)')
    assert len(lines) == 3


def test_watch_follows_the_heartbeat(tmp_path):
    hb = tmp_path / 'plant.heartbeat'
    beats = iter(['1.0 -1 0.01 20\n'] * 3 + [f'1.0 {k} 0.01 20\n' for k in range(0, 2001, 100)])
    clk = Clock()

    def sleep(dt):
        clk.t += dt
        try:
            hb.write_text(next(beats))
        except StopIteration:
            raise AssertionError('watch did not stop at the end of the run') from None

    hb.write_text('1.0 -1 0.01 20\n')
    out = io.StringIO()
    assert watch(hb, None, 'h', stream=out, interval=1.0, tty=False, clock=clk, sleep=sleep) == 0
    lines = out.getvalue().splitlines()
    assert 'starting the graph' in lines[0]
    assert re.match(r'h: 20\.0/20\.0 s \(100 %\), elapsed 00:04, done, 5\.0x real time$', lines[-1]), lines[-1]


def test_watch_reports_the_rate_when_it_first_sees_the_last_step(tmp_path):
    # a short run on a fast machine: the watcher's first read is already the end of the run;
    # the rate is the plant's (3 s simulated between 100.0 and 100.6 s of its clock: 5x)
    hb = tmp_path / 'plant.heartbeat'
    hb.write_text('100.600 300 0.01 3 ended 100.000\n')
    out = io.StringIO()
    assert watch(hb, None, 's', stream=out, interval=1.0, tty=False, clock=Clock(), sleep=lambda dt: None) == 0
    line = out.getvalue().splitlines()[-1]
    assert re.match(r's: 3\.0/3\.0 s \(100 %\), elapsed 00:00, done, 5\.0x real time$', line), line


def test_heartbeat_of_an_old_plant_is_ignored(tmp_path):
    f = tmp_path / 'hb'
    f.write_text('1797367001.619\n')
    assert read_heartbeat(f) is None and read_heartbeat(tmp_path / 'none') is None
    f.write_text('1797367001.619 400 0.01 4\n')
    assert read_heartbeat(f) == (400, 0.01, 4.0)


# --- run_scenario.sh: a live line on a terminal, a few plain lines in a log ---------------------------------
def _short_scenario(tmp_path, duration=3.0):
    f = tmp_path / 'short.yaml'
    f.write_text(f'description: progress test\nduration: {duration}\nseed: 0\ntrajectory: {{kind: helix}}\n')
    return f


@pytest.mark.ros
def test_run_scenario_progress_in_a_log(tmp_path):
    r = subprocess.run([str(ROOT / 'scripts' / 'run_scenario.sh'), str(_short_scenario(tmp_path)), 'dsmc',
                        '--out', str(tmp_path / 'run')], capture_output=True, text=True, timeout=180)
    assert r.returncode == 0, r.stderr
    lines = [ln for ln in r.stderr.splitlines() if ln.startswith('short/dsmc: ')]
    assert '\r' not in r.stderr and 1 <= len(lines) <= 4, r.stderr
    assert re.match(r'short/dsmc: 3\.0/3\.0 s \(100 %\), elapsed \d\d:\d\d, done, [\d.]+x real time$', lines[-1])


@pytest.mark.ros
def test_run_scenario_progress_on_a_terminal(tmp_path):
    master, slave = pty.openpty()
    p = subprocess.Popen([str(ROOT / 'scripts' / 'run_scenario.sh'), str(_short_scenario(tmp_path, 6.0)), 'dsmc',
                          '--out', str(tmp_path / 'run')], stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                         stderr=slave)
    os.close(slave)
    chunks = []
    while True:
        try:
            data = os.read(master, 4096)
        except OSError:       # the terminal's other end closed: the run is over
            break
        if not data:
            break
        chunks.append(data)
    assert p.wait(timeout=180) == 0
    os.close(master)
    text = b''.join(chunks).decode(errors='replace')
    frames = [f for f in re.split(r'[\r\n]+', text) if f.startswith('short/dsmc: ')]
    assert len(frames) >= 4, text                   # redrawn while it runs, not once at the end
    assert text.count('\n') <= 3, text              # ... on one line
    sims = [float(m.group(1)) for f in frames for m in [re.search(r'\] ([\d.]+)/6\.0 s', f)] if m]
    assert sims == sorted(sims) and sims[-1] == 6.0 and 'x real time' in frames[-1] and 'ETA' in ''.join(frames)
