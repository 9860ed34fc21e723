"""The progress display (cli/progress.py): one live line on a terminal, occasional plain lines
otherwise, and the watcher that follows a plant heartbeat."""
from __future__ import annotations

import io
import re

from quad_psmc.cli.progress import Progress, format_seconds, read_heartbeat, watch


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
    """The API the campaign engine uses (issue 12): total, label, unit, failures, note, message."""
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


def test_heartbeat_of_an_old_plant_is_ignored(tmp_path):
    f = tmp_path / 'hb'
    f.write_text('1797367001.619\n')
    assert read_heartbeat(f) is None and read_heartbeat(tmp_path / 'none') is None
    f.write_text('1797367001.619 400 0.01 4\n')
    assert read_heartbeat(f) == (400, 0.01, 4.0)
