"""The project's on-disk cache: compiled MPC solvers, the plant's compiled RK4, the message
definitions the recorder writes into its bags, and the one way a C library is compiled into it.
Everything in it can be rebuilt; removing the folder only costs the next run the time to build it
again."""
from __future__ import annotations

import os
import shlex
import shutil
import subprocess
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


def compile_shared(cc: str, cflags, source: Path, lib: Path, link=(), timeout: float | None = None) -> Path:
    """Compile C file ``source`` with ``cc`` and ``cflags`` (then ``link``) into shared library
    ``lib``, atomically: it is built beside ``lib`` and renamed into place, so a process building
    it at the same time never sees half a file. Readable by every user of a shared cache.
    Raises RuntimeError with the compiler's first words when it fails."""
    lib = Path(lib)
    lib.parent.mkdir(parents=True, exist_ok=True)
    fd, part = tempfile.mkstemp(prefix=lib.stem + '.', suffix='.so.tmp', dir=lib.parent)
    os.close(fd)
    try:
        res = subprocess.run([*shlex.split(cc), *cflags, str(source), '-o', part, *link], capture_output=True,
                             text=True, timeout=timeout)
        if res.returncode != 0:
            raise RuntimeError(f'{cc} failed: {res.stderr.strip()[:300]}')
        os.chmod(part, 0o755)    # mkstemp's 0600 would hide it from the other users of a shared cache
        os.replace(part, lib)
    finally:
        if os.path.exists(part):
            os.unlink(part)
    return lib
