"""A progress display for long commands: a bar on a terminal, plain periodic lines otherwise.

    p = Progress(total=40, label='campaign', unit='runs')
    p.update(done=3, failures=1, note='case2-dsmc-tuned-3')   # as often as you like
    p.close()

On a TTY it redraws one line (``\\r``) at most every ``tty_interval`` s: bar, done/total, ETA,
failures, a note. Otherwise (a log file, CI) it prints one line every ``interval`` s and when
``done`` reaches ``total``. The ETA is the remaining amount at the rate seen since ``start``
(``done_at_start`` excludes work that was already done, e.g. by a resumed campaign).
"""
from __future__ import annotations

import math
import shutil
import sys
import time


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
                 tty: bool | None = None, clock=time.monotonic):
        self.total, self.label, self.unit = total, label, unit
        self.stream = stream if stream is not None else sys.stderr
        self.tty = bool(getattr(self.stream, 'isatty', lambda: False)()) if tty is None else tty
        self.interval = tty_interval if self.tty else interval
        self.failures_name = failures_name
        self.clock = clock
        self.t0 = clock()
        self.done0 = done_at_start
        self.done, self.failures, self.note = done_at_start, 0, ''
        self._last = -math.inf
        self._closed = False
        self._printed_done = False   # plain mode: the line saying done/total is printed once
        self._width = 0

    def eta(self) -> float:
        rate_done = self.done - self.done0
        if rate_done <= 0:
            return math.nan
        return (self.clock() - self.t0) / rate_done * max(self.total - self.done, 0)

    def text(self) -> str:
        frac = self.done / self.total if self.total else 1.0
        num = f'{self.done:g}/{self.total:g}{" " + self.unit if self.unit else ""}'
        parts = [f'{num} ({100 * frac:.0f} %)', f'elapsed {format_seconds(self.clock() - self.t0)}',
                 f'ETA {format_seconds(self.eta())}' if self.done < self.total else 'done']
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
            cols = shutil.get_terminal_size((100, 20)).columns
            body = prefix + self.bar(24) + ' ' + self.text()
            body = body[:cols - 1]
            pad = max(self._width - len(body), 0)
            self._width = len(body)
            self.stream.write('\r' + body + ' ' * pad)
        else:
            self.stream.write(prefix + self.text() + '\n')
        self.stream.flush()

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
