"""On-disk cache of compiled CasADi functions (docs/mpc.md, "Compiled code and its cache").

The functions are generated as C, compiled with the system C compiler into a shared library in the
cache directory (``$QUAD_PSMC_CACHE_DIR``, default ``~/.cache/quad_psmc``) whose file name is a hash
of the generated source, a tag (the solver plugin), the compiler flags and the CasADi version. A
later process that builds the same problem finds the library and loads it (no compiler run).
Without a working compiler the caller runs CasADi's virtual machine instead (same results, slower).
"""
from __future__ import annotations

import copy
import hashlib
import json
import os
import tempfile
import time
import warnings
from pathlib import Path

import casadi as ca

from quad_psmc.core.cache import cache_dir, compile_shared, find_compiler

#: Compiler flags for the generated code. -O1: ~10 s compile for N = 15-20, and as fast at run
#: time as -O2/-O3 here (which take minutes on the unrolled Hessian).
CFLAGS = ('-O1', '-fPIC', '-shared')


def compiled_library(name: str, tag: str, functions, meta: dict, cache: Path, cc: str, extra_source: str = '',
                     link=()) -> tuple[Path, bool]:
    """(library path, found in the cache) for ``functions``; compiles on a miss (atomic rename).
    ``extra_source`` is appended to the generated C (hand-written code calling it), ``link`` are
    flags after the source (include and library paths, libraries); both are part of the hash."""
    cg = ca.CodeGenerator('qpsmc_nlp.c', {'with_header': False})
    for f in functions:
        cg.add(f)
    with tempfile.TemporaryDirectory(prefix='qpsmc_gen_') as tmp:
        src = Path(cg.generate(tmp + os.sep))
        if extra_source:
            src.write_text(src.read_text() + extra_source)
        code = src.read_bytes()
        key = hashlib.sha256(b'\0'.join([code, tag.encode(), ' '.join(CFLAGS).encode(), ' '.join(link).encode(),
                                        ca.__version__.encode()])).hexdigest()[:20]
        lib = cache / f'{name}_{tag}_{key}.so'
        if lib.is_file():
            return lib, True
        compile_shared(cc, CFLAGS, src, lib, link)
    meta = dict(meta, name=name, tag=tag, cflags=list(CFLAGS), casadi=ca.__version__,
                created=time.strftime('%Y-%m-%dT%H:%M:%S'))
    lib.with_suffix('.json').write_text(json.dumps(meta, indent=1))
    return lib, False


class CompiledLibrary:
    """The outcome of ``compile_and_load``: what was loaded, from where, and whether it was cached."""

    def __init__(self, loaded, path: Path, cache_hit: bool):
        self.loaded, self.path, self.cache_hit = loaded, path, cache_hit


def compile_and_load(name: str, tag: str, functions, meta: dict, load, cache: Path | None = None,
                     extra_source: str = '', link=()):
    """``load(path)`` of the compiled ``functions`` (a damaged cached library is rebuilt once);
    ``extra_source``, ``link``: as ``compiled_library``.

    Returns a ``CompiledLibrary`` or, after a ``RuntimeWarning``, None: no compiler, or compiling or
    loading failed; the caller then runs its functions uncompiled.
    """
    cache = cache_dir() if cache is None else Path(cache)
    cc = find_compiler()
    if not cc:
        warnings.warn('quad_psmc: no C compiler found; the MPC solver runs uncompiled (slower)',
                      RuntimeWarning, stacklevel=4)
        return None
    try:
        lib, hit = compiled_library(name, tag, functions, meta, cache, cc, extra_source, link)
        try:
            return CompiledLibrary(load(lib), lib, hit)
        except Exception:
            if not hit:
                raise
            lib.unlink(missing_ok=True)   # a damaged cached library: build it again, once
            lib, hit = compiled_library(name, tag, functions, meta, cache, cc, extra_source, link)
            return CompiledLibrary(load(lib), lib, hit)
    except Exception as exc:  # compiler or loader trouble: keep running, uncompiled
        warnings.warn(f'quad_psmc: compiling the MPC solver failed ({str(exc).splitlines()[0]}); '
                      'running uncompiled (slower)', RuntimeWarning, stacklevel=4)
        return None


def fresh_copy(obj):
    """A shallow copy of a solver without the methods replaced on the instance (a test's stand-in,
    or a method put back by assignment, would still be bound to the original)."""
    out = copy.copy(obj)
    for name in [n for n, v in vars(out).items() if callable(v) and callable(getattr(type(out), n, None))]:
        del out.__dict__[name]
    return out
