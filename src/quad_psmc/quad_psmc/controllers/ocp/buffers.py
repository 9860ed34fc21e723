"""CasADi functions evaluated on numpy arrays bound once (``Function.buffer``): a call costs ~1 us
instead of ~5-25 us per argument converted between numpy and CasADi, which is most of what a
Python control step spends outside the solvers.

Only for plain expression graphs and compiled externals: CasADi 3.8.2's buffer skips the per-call
set-up that solvers (``conic``, ``nlpsol``) need; a buffered HPIPM returned the first QP's solution
on every later call (measured), so those are called with ``Function.call`` on CasADi matrices.
"""
from __future__ import annotations

import casadi as ca
import numpy as np


class BoundFunction:
    """``f`` with its inputs and outputs bound to numpy arrays (``args``, ``res``, nonzeros in
    column-major order). Write the inputs in place, call, read the outputs (overwritten by the next
    call). ``inputs[i]`` may be an existing array to share (e.g. another function's output), and
    ``outputs[i]`` an array to write into (e.g. the one a solver reads)."""

    def __init__(self, f: ca.Function, inputs=None, outputs=None):
        inputs = list(inputs or []) + [None] * (f.n_in() - len(inputs or []))
        outputs = list(outputs or []) + [None] * (f.n_out() - len(outputs or []))
        self.f = f
        self.args = [np.zeros(max(f.nnz_in(i), 1)) if a is None else a for i, a in enumerate(inputs)]
        self.res = [np.zeros(max(f.nnz_out(i), 1)) if r is None else r for i, r in enumerate(outputs)]
        for what, arrays, nnz in (('input', self.args, f.nnz_in), ('output', self.res, f.nnz_out)):
            for i, a in enumerate(arrays):
                if a.dtype != np.float64 or not a.flags.c_contiguous or a.size < nnz(i):
                    raise ValueError(f'{f.name()}: {what} {i} must be a contiguous float64 array of {nnz(i)}')
        self._buf, self._eval = f.buffer()
        for i, a in enumerate(self.args):
            self._buf.set_arg(i, memoryview(a))
        for i, r in enumerate(self.res):
            self._buf.set_res(i, memoryview(r))

    def __call__(self) -> list:
        self._eval()
        return self.res

    def stats(self) -> dict:
        return self._buf.stats()
