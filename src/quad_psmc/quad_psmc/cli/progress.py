"""A progress display for long commands: a bar on a terminal, plain periodic lines otherwise.

    p = Progress(total=40, label='campaign', unit='runs')
    p.update(done=3, failures=1, note='case2-dsmc-tuned-3')   # as often as you like
    p.close()

On a TTY it redraws one line (``\\r``) at most every ``tty_interval`` s: bar, done/total, ETA,
failures, a note. Otherwise (a log file, CI) it prints one line every ``interval`` s and when
``done`` reaches ``total``. The ETA is the remaining amount at the rate seen since ``start``
(``done_at_start`` excludes work that was already done, e.g. by a resumed campaign).
``rate_unit`` adds the rate to the line (``rate_unit='x real time'`` with simulated seconds as
the amount: the real-time factor); ``restart()`` starts the clock again (a run whose first step
comes after a start-up phase); ``value_format`` formats done and total (``'.1f'``).

``python -m quad_psmc.cli.progress watch HEARTBEAT --pid PID`` shows the progress of one graph
run (run_scenario.sh starts it): the plant writes ``unix_time step dt duration state
first_step_unix_time`` into its heartbeat file every 0.2 s (wall); this follows it until the run
reaches its duration or PID exits. The real-time factor comes from the plant's two times, so a
short run whose first beat the watcher sees is already the last still reports it.
"""
from __future__ import annotations

import argparse
import io
import math
import os
import shutil
import signal
import sys
import time
from pathlib import Path


def format_seconds(s: float) -> str:
    if not math.isfinite(s) or s < 0:
        return '--:--'
    s = int(round(s))
    h, rem = divmod(s, 3600)
    m, sec = divmod(rem, 60)
    return f'{h}:{m:02d}:{sec:02d}' if h else f'{m:02d}:{sec:02d}'


class Progress:
    def __init__(self, total: float, label: str = '', unit: str = '', stream=None, interval: float = 10.0,
                 tty_interval: float = 0.2, done_at_start: float = 0.0, failures_name: str = 'failed',
                 tty: bool | None = None, clock=time.monotonic, rate_unit: str | None = None,
                 value_format: str = 'g', width: int | None = None):
        self.total, self.label, self.unit = total, label, unit
        self.stream = stream if stream is not None else sys.stderr
        self.tty = bool(getattr(self.stream, 'isatty', lambda: False)()) if tty is None else tty
        self.interval = tty_interval if self.tty else interval
        self.failures_name = failures_name
        self.rate_unit, self.value_format, self.width = rate_unit, value_format, width
        self.clock = clock
        self.t0 = clock()
        self.done0 = done_at_start
        self.done, self.failures, self.note = done_at_start, 0, ''
        self._last = -math.inf
        self._closed = False
        self._printed_done = False   # plain mode: the line saying done/total is printed once
        self._width = 0
        self.rate_override: float | None = None

    def restart(self) -> None:
        """Measure rate and ETA from now on (from the current ``done``)."""
        self.t0, self.done0 = self.clock(), self.done

    def rate(self) -> float:
        """Amount per wall second since the start (NaN before any); ``rate_override`` when the
        source measures its own rate (a plant heartbeat)."""
        if self.rate_override is not None:
            return self.rate_override
        dt = self.clock() - self.t0
        return (self.done - self.done0) / dt if dt > 0 and self.done > self.done0 else math.nan

    def eta(self) -> float:
        rate_done = self.done - self.done0
        if rate_done <= 0:
            return math.nan
        return (self.clock() - self.t0) / rate_done * max(self.total - self.done, 0)

    def text(self) -> str:
        frac = self.done / self.total if self.total else 1.0
        f = self.value_format
        num = f'{self.done:{f}}/{self.total:{f}}{" " + self.unit if self.unit else ""}'
        parts = [f'{num} ({100 * frac:.0f} %)', f'elapsed {format_seconds(self.clock() - self.t0)}',
                 f'ETA {format_seconds(self.eta())}' if self.done < self.total else 'done']
        if self.rate_unit is not None:
            r = self.rate()
            if math.isfinite(r):
                parts.append(f'{r:.1f}{self.rate_unit}')
        if self.failures:
            parts.append(f'{self.failures_name}: {self.failures}')
        if self.note:
            parts.append(self.note)
        return ', '.join(parts)

    def bar(self, width: int) -> str:
        frac = min(max(self.done / self.total if self.total else 1.0, 0.0), 1.0)
        n = int(round(frac * width))
        return '[' + '#' * n + '.' * (width - n) + ']'

    def update(self, done: float | None = None, failures: int | None = None, note: str | None = None,
               force: bool = False) -> None:
        if done is not None:
            self.done = done
        if failures is not None:
            self.failures = failures
        if note is not None:
            self.note = note
        now = self.clock()
        finished = self.done >= self.total
        if not (force or finished or now - self._last >= self.interval):
            return
        if not self.tty and finished:
            if self._printed_done:
                return
            self._printed_done = True
        self._last = now
        self._draw()

    def _draw(self) -> None:
        prefix = f'{self.label}: ' if self.label else ''
        if self.tty:
            cols = self.width or self._columns()
            text = self.text()
            room = cols - 1 - len(prefix) - len(text) - 3
            # a narrow terminal: a shorter bar, then none (the numbers matter more)
            body = prefix + (self.bar(min(24, room)) + ' ' if room >= 8 else '') + text
            body = body[:cols - 1]
            pad = max(self._width - len(body), 0)
            self._width = len(body)
            self.stream.write('\r' + body + ' ' * pad)
        else:
            self.stream.write(prefix + self.text() + '\n')
        self.stream.flush()

    def _columns(self) -> int:
        try:
            return os.get_terminal_size(self.stream.fileno()).columns or 100
        except (AttributeError, OSError, ValueError, io.UnsupportedOperation):
            return shutil.get_terminal_size((100, 20)).columns

    def message(self, line: str) -> None:
        """A line of its own (the bar is redrawn below it)."""
        if self.tty and self._width:
            self.stream.write('\r' + ' ' * self._width + '\r')
            self._width = 0
        self.stream.write(line + '\n')
        self.stream.flush()
        if self.tty:
            self._draw()

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        if self.tty:
            self._draw()
            self.stream.write('\n')
            self.stream.flush()
        elif not self._printed_done:
            self._printed_done = True
            self._draw()


# --- one graph run, from the plant's heartbeat ------------------------------------------------------
def read_heartbeat(path: Path):
    """(step, dt, duration) from a plant heartbeat file, or None (absent, empty, or written by a
    plant that only stamps the time)."""
    beat = read_heartbeat_times(path)
    return None if beat is None else beat[:3]


def read_heartbeat_times(path: Path):
    """(step, dt, duration, written_unix, first_step_unix) from a heartbeat file, or None;
    first_step_unix is None before the run starts (and from a plant that does not write it)."""
    try:
        parts = Path(path).read_text().split()
        step, dt, duration, written = int(parts[1]), float(parts[2]), float(parts[3]), float(parts[0])
    except (OSError, ValueError, IndexError):
        return None
    try:
        first = float(parts[5])
    except (ValueError, IndexError):
        first = None
    return step, dt, duration, written, first


def _alive(pid: int | None) -> bool:
    if pid is None:
        return True
    try:
        stat = Path(f'/proc/{pid}/stat').read_text()
        return stat[stat.rindex(')') + 2] != 'Z'
    except (OSError, ValueError, IndexError):
        return False


def watch(heartbeat: Path, pid: int | None = None, label: str = '', total: float | None = None, stream=None,
          interval: float = 10.0, poll: float = 0.2, tty: bool | None = None, clock=time.monotonic,
          sleep=time.sleep, stop=lambda: False) -> int:
    """Follow a run's heartbeat until it reaches its duration, ``pid`` exits or ``stop()``; returns 0."""
    prog = None
    stepping = False

    def beat() -> bool:
        """Read the heartbeat once and redraw; True once the run has reached its duration."""
        nonlocal prog, stepping
        hb = read_heartbeat_times(heartbeat)
        if hb is None:
            return False
        step, dt, duration, written, first = hb
        sim = max(step, 0) * dt
        if prog is None:
            prog = Progress(total or duration or math.inf, label, 's', stream=stream, interval=interval,
                            tty=tty, clock=clock, rate_unit='x real time', value_format='.1f')
        if step >= 0 and not stepping:
            stepping = True
            prog.done = sim
            prog.restart()   # rate and ETA from the first step seen, not from the start-up
        if first is not None and written > first:
            # the plant's own clock: right even when the first beat read is the last step
            prog.rate_override = sim / (written - first)
        prog.update(sim, note='' if stepping else 'starting the graph')
        return sim >= prog.total

    try:
        reached = False
        while not stop() and _alive(pid):
            if beat():
                reached = True
                break
            sleep(poll)
        if not reached:
            beat()     # stopped between two polls: the last beat the plant wrote is the line's last frame
    finally:
        if prog is not None:
            prog.close()
    return 0


class _Stopped(Exception):
    pass


def _raise_stopped(*_):
    raise _Stopped


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog='progress', description='progress line of a graph run (from the plant '
                                 'heartbeat): simulated time / duration, real-time factor, ETA')
    sub = ap.add_subparsers(dest='cmd', required=True)
    w = sub.add_parser('watch', help='follow HEARTBEAT until the run ends or PID exits')
    w.add_argument('heartbeat', type=Path)
    w.add_argument('--pid', type=int, help='stop when this process exits')
    w.add_argument('--label', default='')
    w.add_argument('--interval', type=float, default=10.0, help='s between lines when not a terminal (10)')
    args = ap.parse_args(argv)
    signal.signal(signal.SIGTERM, _raise_stopped)   # how run_scenario.sh ends it: the line is closed
    try:
        return watch(args.heartbeat, args.pid, args.label, interval=args.interval)
    except _Stopped:
        return 0
    except KeyboardInterrupt:
        return 130


if __name__ == '__main__':
    sys.exit(main())
