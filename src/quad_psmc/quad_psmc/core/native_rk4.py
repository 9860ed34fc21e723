"""The plant's RK4 substeps in C: the same arithmetic as ``model.derivative`` and ``model.rk4``,
bit for bit, about 40 times faster.

The truth model integrates 4 x substeps derivative calls per control period. In Python that is
about 0.1 ms of every 10 ms step (five substeps), which is a third of a DSMC run in process and
sits on the lockstep graph's critical path. The C source below is the Python code written out
operation by operation, in the same order, compiled without contraction into fused multiply-adds
(``-ffp-contract=off``) and without the compiler's own sine and cosine (``-fno-builtin``, so both
call the C library as Python's ``math`` does). The result is the same IEEE double in every bit;
``test_model.py`` checks it on random states and inputs.

The library is compiled once per source and compiler into the cache folder
(``$QUAD_PSMC_CACHE_DIR``, default ``~/.cache/quad_psmc``) and loaded from there by later
processes. Without a C compiler, or with ``QUAD_PSMC_NATIVE_PLANT=0``, :func:`load` returns None
and the plant runs the Python code (the same numbers, slower).
"""
from __future__ import annotations

import ctypes
import hashlib
import os
import platform
import sys
import tempfile
from pathlib import Path

from quad_psmc.core.cache import cache_dir, compile_shared, find_compiler

#: flags that keep the arithmetic exactly as written (no fused multiply-adds, no fast math, the
#: C library's sin and cos)
CFLAGS = ('-O2', '-fPIC', '-shared', '-ffp-contract=off', '-fno-fast-math', '-fno-builtin')

#: the parameters ``rk4`` reads, in this order (what ``model.derivative`` works out once)
PARAMS = ('m', 'tm', 'nkx', 'nky', 'nkz', 'g', 'f0', 'f1', 'f2', 't0', 't1', 't2', 'q0', 'q1', 'q2',
          'ix', 'iy', 'iz')

SOURCE = r'''
#include <math.h>

static void f(const double *p, const double *s, double *d)
{
    const double m = p[0], tm = p[1], nkx = p[2], nky = p[3], nkz = p[4], g = p[5];
    const double f0 = p[6], f1 = p[7], f2 = p[8], t0 = p[9], t1 = p[10], t2 = p[11];
    const double q0 = p[12], q1 = p[13], q2 = p[14], ix = p[15], iy = p[16], iz = p[17];
    const double iyz = iy - iz, izx = iz - ix, ixy = ix - iy;
    const double vx = s[3], vy = s[4], vz = s[5], phi = s[6], theta = s[7], psi = s[8];
    const double wx = s[9], wy = s[10], wz = s[11];
    const double cf = cos(phi), sf = sin(phi);
    const double ct = cos(theta), st = sin(theta);
    const double cp = cos(psi), sp = sin(psi);
    const double tt = st / ct;
    d[0] = vx;
    d[1] = vy;
    d[2] = vz;
    d[3] = (cf * st * cp + sf * sp) * tm + (nkx * vx + f0) / m;
    d[4] = (cf * st * sp - sf * cp) * tm + (nky * vy + f1) / m;
    d[5] = cf * ct * tm - g + (nkz * vz + f2) / m;
    d[6] = wx + sf * tt * wy + cf * tt * wz;
    d[7] = cf * wy - sf * wz;
    d[8] = (sf * wy + cf * wz) / ct;
    d[9] = (iyz * wy * wz + t0 + q0) / ix;
    d[10] = (izx * wz * wx + t1 + q1) / iy;
    d[11] = (ixy * wx * wy + t2 + q2) / iz;
}

/* n classical RK4 steps of length dt on s (12 doubles, in place) */
void qpsmc_rk4(const double *p, double *s, double dt, int n)
{
    const double hh = 0.5 * dt, d6 = dt / 6.0;
    double k1[12], k2[12], k3[12], k4[12], y[12];
    int i, j;
    for (j = 0; j < n; j++) {
        f(p, s, k1);
        for (i = 0; i < 12; i++) y[i] = s[i] + hh * k1[i];
        f(p, y, k2);
        for (i = 0; i < 12; i++) y[i] = s[i] + hh * k2[i];
        f(p, y, k3);
        for (i = 0; i < 12; i++) y[i] = s[i] + dt * k3[i];
        f(p, y, k4);
        for (i = 0; i < 12; i++) s[i] = s[i] + d6 * (k1[i] + 2 * k2[i] + 2 * k3[i] + k4[i]);
    }
}
'''

_LOADED: list = []    # [NativeRK4 or None] once tried in this process


def _build(cc: str, cache: Path) -> Path:
    # the machine too: a cache folder shared between architectures (a network home) keeps one of each
    key = hashlib.sha256('\0'.join([SOURCE, cc, platform.machine(), *CFLAGS]).encode()).hexdigest()[:16]
    lib = cache / f'plant_rk4_{key}.so'
    if lib.is_file():
        return lib
    with tempfile.TemporaryDirectory(prefix='qpsmc_rk4_') as tmp:
        src = Path(tmp) / 'plant_rk4.c'
        src.write_text(SOURCE)
        compile_shared(cc, CFLAGS, src, lib, link=('-lm',), timeout=120)
    return lib


class NativeRK4:
    """The loaded library: ``rk4(params, s, dt, n)`` as ``model.rk4`` with ``model.derivative``'s
    closure given as its 18 numbers (``PARAMS``); ``s`` a sequence of 12 floats, a tuple back.
    Each call has its own buffers: the C call runs without the GIL, so threads may overlap."""

    def __init__(self, path: Path):
        self.path = path
        lib = ctypes.CDLL(str(path))
        self._fn = lib.qpsmc_rk4
        self._fn.restype = None
        self._fn.argtypes = [ctypes.POINTER(ctypes.c_double), ctypes.POINTER(ctypes.c_double), ctypes.c_double,
                             ctypes.c_int]
        self._params_t, self._state_t = ctypes.c_double * len(PARAMS), ctypes.c_double * 12

    def rk4(self, params, s, dt: float, n: int) -> tuple:
        """``n`` RK4 steps of length ``dt`` from ``s`` (12 floats) under ``params`` (the 18 numbers of
        ``PARAMS``, as ``model.derivative_params`` gives them): the new state, a tuple of floats."""
        if len(params) != len(PARAMS) or len(s) != 12:   # ctypes would pad a short one with zeros
            raise ValueError(f'rk4 takes {len(PARAMS)} parameters and 12 states, got {len(params)} and {len(s)}')
        state = self._state_t(*s)
        self._fn(self._params_t(*params), state, dt, n)
        return tuple(state)


def load() -> NativeRK4 | None:
    """The compiled RK4 (compiled on first use, then from the cache), or None where there is no
    compiler, the build fails or ``QUAD_PSMC_NATIVE_PLANT=0``: the plant then runs the Python
    code. Tried once per process."""
    if not _LOADED:
        native = None
        cc = find_compiler()
        if os.environ.get('QUAD_PSMC_NATIVE_PLANT', '1') != '0' and cc:
            try:
                native = NativeRK4(_build(cc, cache_dir()))
            except Exception as exc:  # noqa: BLE001 - any failure: the Python code gives the same numbers
                print(f'note: the plant integrates in Python (its compiled RK4 did not build or load: '
                      f'{type(exc).__name__}: {str(exc)[:160]})', file=sys.stderr)
                native = None
        _LOADED.append(native)
    return _LOADED[0]
