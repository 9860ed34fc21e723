"""argparse with one-line errors (``prog: error: ...``, exit 2), as every quad_psmc command."""
from __future__ import annotations

import argparse
import sys


class OneLineParser(argparse.ArgumentParser):
    def error(self, message):
        print(f'{self.prog}: error: {message}', file=sys.stderr)
        raise SystemExit(2)


def summary(doc: str) -> str:
    """A module docstring's first paragraph as one line (the ``--help`` description): its first
    line alone stops mid-sentence when the paragraph wraps."""
    para = (doc or '').strip().split('\n\n')[0]
    return ' '.join(para.split()).replace('``', '')
