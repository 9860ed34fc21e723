"""The project's on-disk cache: compiled MPC solvers, the plant's compiled RK4, the message
definitions the recorder writes into its bags. Everything in it can be rebuilt; removing the
folder only costs the next run the time to build it again."""
from __future__ import annotations

import os
import shutil
import tempfile
from pathlib import Path


def cache_dir() -> Path:
    """``$QUAD_PSMC_CACHE_DIR`` or ``~/.cache/quad_psmc`` (a folder of the temporary directory for
    a user without a home, e.g. a service account in a container)."""
    env = os.environ.get('QUAD_PSMC_CACHE_DIR')
    if env:
        return Path(env).expanduser()
    try:
        return Path.home() / '.cache' / 'quad_psmc'
    except (RuntimeError, KeyError):   # no HOME and no passwd entry
        return Path(tempfile.gettempdir()) / f'quad_psmc-cache-{os.getuid()}'


def find_compiler() -> str | None:
    """The C compiler: ``$CC``, else ``gcc``, else ``cc``; None without one."""
    return os.environ.get('CC') or shutil.which('gcc') or shutil.which('cc')
