"""The real-time iteration in one compiled C call (docs/mpc.md, "Real-time iteration"): the QP data
of each SQP step come from a CasADi function generated as C, HPIPM solves the QP through its own
C interface, and a small driver (``DRIVER_C`` below) runs the iterations, all in one shared
library called through ctypes on numpy buffers: no CasADi matrices, no statistics dictionary,
no Python between the iterations.

The QP is the one ``rti.qp_data_function`` gives CasADi's HPIPM interface, written stage by stage
for HPIPM (``x_{k+1} = A_k x_k + B_k u_k + b_k``, cost ``1/2 [u; x]' [R S; S' Q] [u; x] + r'u + q'x``):

- the measured state is not a variable: stage 0 has no states (``nx_0 = 0``), so its 12 fixed
  bounds (which CasADi's interface hands to the interior point as boxes with equal sides) are gone;
- only the finite bounds are boxes: the inputs (eq. 28), PSMC's slacks (``e >= 0``; the upper side
  ``INF_QP`` as before) and the angles of ``x_1 .. x_N``; CasADi's interface boxes every variable
  (the free ones at +-``INF_QP``), which never binds;
- PSMC's band rows stay general constraints of stage N-1 (``C``, ``D``; infinite sides +-``INF_QP``).

Same optimum (the dropped bounds never bind), same modes (``speed_abs`` with ``res_m_max = 1e-10``,
a failed QP solved again in ``robust`` mode), same iteration rule as ``rti.RTISolver``
(``test_native_rti_matches_the_casadi_path_step_by_step``). HPIPM and BLASFEO are the libraries the
pinned CasADi wheel ships (its ``include`` folder has their headers), so nothing is downloaded.
"""
from __future__ import annotations

import ctypes
import math
import os
from dataclasses import dataclass

import casadi as ca
import numpy as np

from quad_psmc.controllers.ocp.dynamics import NX
from quad_psmc.controllers.ocp.nlp import ShootingOCP

#: what an infinite side of a constraint becomes (CasADi's interface: its ``inf`` option, 1e6 here)
INF_QP = 1e6
#: the fields of one stage, in the order of ``StageLayout.offsets`` (and of the driver's enum)
FIELDS = ('A', 'B', 'b', 'Q', 'S', 'R', 'q', 'r', 'lbx', 'ubx', 'lbu', 'ubu', 'C', 'D', 'lg', 'ug')
#: HPIPM's modes (``enum hpipm_mode``)
MODES = {'speed_abs': 0, 'speed': 1, 'balance': 2, 'robust': 3}
#: the interior point of each QP (as ``rti.qp_options``): fast mode, then the robust retry
FAST = ('speed_abs', 50, 1e-10)
ROBUST = ('robust', 50, None)     # None: the mode's own tolerance
#: ``info`` entries the driver writes
INFO = ('ok', 'iterations', 'qp_iterations', 'step', 'cost', 'retries', 'time_s', 'eval_error', 'unconstrained')


def casadi_dir() -> str:
    """The installed CasADi package folder: its ``libhpipm.so``, ``libblasfeo.so`` and headers."""
    return os.path.dirname(os.path.realpath(ca.__file__))


def link_flags() -> list[str]:
    """Compiler flags that build the driver against the HPIPM and BLASFEO of the CasADi wheel."""
    d = casadi_dir()
    return [f'-I{os.path.join(d, "include")}', f'-L{d}', f'-Wl,-rpath,{d}', '-lhpipm', '-lblasfeo', '-lm']


def available() -> bool:
    """Whether this CasADi ships what the native path builds on."""
    d = casadi_dir()
    return all(os.path.exists(os.path.join(d, f)) for f in
               ('libhpipm.so', 'libblasfeo.so', os.path.join('include', 'hpipm_d_ocp_qp_ipm.h')))


@dataclass(frozen=True)
class StageLayout:
    """HPIPM's stage dimensions of the 'qp' layout and where each stage's blocks sit in the flat
    output of the stage-data function (``offsets[field][k]``, -1 where the stage has none)."""

    N: int
    nx: tuple
    nu: tuple
    nbx: tuple
    nbu: tuple
    ng: tuple
    xoff: tuple      # first index of x_k in w (-1 for stage 0: not a variable)
    uoff: tuple      # first index of the stage's inputs (u_k, then PSMC's slacks at k = N-1)
    idxbx: tuple     # per stage: which states are boxed
    offsets: dict
    size: int        # length of the flat output
    held: tuple      # per stage, per input: 1 for PSMC's slacks (substituted in the unconstrained try)
    held_rows: tuple  # per stage, per input: the (up to 2) general rows of the stage a held input is in
    decoupled: bool  # the held inputs enter no cost cross term, no dynamics, one per row, after the
                     # free inputs of their stage (the unconstrained try is exact; else it is off)

    def packed(self, nv: int, np_: int) -> np.ndarray:
        """The layout as the int32 array ``rti_create`` reads."""
        head = [self.N, nv, np_, self.size, NX, int(self.decoupled)]
        per_stage = [v for arr in (self.nx, self.nu, self.nbx, self.nbu, self.ng, self.xoff, self.uoff) for v in arr]
        idx = [i for stage in self.idxbx for i in stage]
        offs = [o for f in FIELDS for o in self.offsets[f]]
        held = [h for stage in self.held for h in stage]
        rows = [r for stage in self.held_rows for pair in stage for r in pair]
        return np.array(head + per_stage + idx + offs + held + rows, dtype=np.int32)


def _stage_inputs(ocp: ShootingOCP, k: int) -> list[int]:
    if k >= ocp.N:
        return []
    u = list(ocp.ui[k])
    return u + list(ocp.ei) if k == ocp.N - 1 else u


def _bound_rows(lo, hi, v):
    """(lower, upper) of ``lo <= v + d <= hi`` in the step ``d``; infinite sides at -+INF_QP."""
    lower = [(lo[i] - v[i]) if math.isfinite(lo[i]) else ca.SX(-INF_QP) for i in range(len(lo))]
    upper = [(hi[i] - v[i]) if math.isfinite(hi[i]) else ca.SX(INF_QP) for i in range(len(hi))]
    return ca.vertcat(*lower), ca.vertcat(*upper)


def _held_rows(ocp: ShootingOCP, Jg, stages, slacks) -> tuple[tuple, bool]:
    """Per stage and input, the stage's general rows a slack enters (-1 padded to 2), and whether the
    structure allows the substitution: each row holds one slack at most, a slack two rows at most,
    the slacks come after the stage's other inputs."""
    n_dyn, ok, out = NX * ocp.N, True, []
    rows_of = {}
    if slacks:
        sp = Jg[list(range(n_dyn, ocp.ng)), slacks].sparsity()
        for r, c in zip(*sp.get_triplet()):
            rows_of.setdefault(slacks[c], []).append(r)
        per_row = np.bincount(np.array(sp.get_triplet()[0], dtype=int), minlength=ocp.ng - n_dyn)
        ok = bool(np.all(per_row <= 1))
    held = set(slacks)
    for u in stages:
        flags = [i in held for i in u]
        ok = ok and flags == sorted(flags)          # free inputs first
        pairs = []
        for i in u:
            rs = rows_of.get(i, []) if i in held else []
            ok = ok and len(rs) <= 2
            pairs.append(tuple((list(rs) + [-1, -1])[:2]))
        out.append(tuple(pairs))
    return tuple(out), ok


def stage_data_function(ocp: ShootingOCP, name: str) -> tuple[ca.Function, StageLayout]:
    """``(w_lin, P) -> (q, J)``: every stage's QP blocks at ``w_lin`` (whose ``x_0`` is the measured
    state) in one flat vector, column-major blocks, and the cost at ``w_lin``; and their layout."""
    if ocp.layout != 'qp':
        raise ValueError("the native real-time iteration needs the 'qp' layout")
    N, w, J, g = ocp.N, ocp.w, ocp.J, ocp.g
    H, grad, Jg = ca.hessian(J, w)[0], ca.gradient(J, w), ca.jacobian(g, w)
    stages = [_stage_inputs(ocp, k) for k in range(N + 1)]
    states = [[]] + [list(ocp.xi[k]) for k in range(1, N + 1)]
    idxbx = [[]] + [[i for i in range(NX) if math.isfinite(ocp.lbx[ocp.xi[k][i]])
                     or math.isfinite(ocp.ubx[ocp.xi[k][i]])] for k in range(1, N + 1)]
    n_term = ocp.ng - NX * N
    offsets = {f: [-1] * (N + 1) for f in FIELDS}
    parts, size = [], 0

    def put(field, k, expr):
        nonlocal size
        v = ca.vec(ca.densify(expr))
        offsets[field][k] = size
        parts.append(v)
        size += v.shape[0]

    for k in range(N + 1):
        u, x = stages[k], states[k]
        if k < N:
            rows = list(range(NX * k, NX * (k + 1)))
            if x:
                put('A', k, -Jg[rows, x])
            put('B', k, -Jg[rows, u])
            put('b', k, -g[rows])
        if x:
            put('Q', k, H[x, x])
            put('q', k, grad[x])
            if u:
                put('S', k, H[u, x])
        if u:
            put('R', k, H[u, u])
            put('r', k, grad[u])
            lo, hi = _bound_rows(ocp.lbx[u], ocp.ubx[u], w[u])
            put('lbu', k, lo)
            put('ubu', k, hi)
        if idxbx[k]:
            xb = [x[i] for i in idxbx[k]]
            lo, hi = _bound_rows(ocp.lbx[xb], ocp.ubx[xb], w[xb])
            put('lbx', k, lo)
            put('ubx', k, hi)
        if k == N - 1 and n_term:
            rows = list(range(NX * N, ocp.ng))
            put('C', k, Jg[rows, list(ocp.xi[k])])
            put('D', k, Jg[rows, u])
            lo, hi = _bound_rows(ocp.lbg[rows], ocp.ubg[rows], g[rows])
            put('lg', k, lo)
            put('ug', k, hi)
    slacks, others = list(ocp.ei), [i for i in range(ocp.nv) if i not in set(ocp.ei)]
    held_rows, decoupled = _held_rows(ocp, Jg, stages, slacks)
    decoupled = decoupled and (not slacks or (H[slacks, others].nnz() == 0
                                               and Jg[list(range(NX * N)), slacks].nnz() == 0))
    layout = StageLayout(
        N=N, nx=tuple(len(x) for x in states), nu=tuple(len(u) for u in stages),
        nbx=tuple(len(i) for i in idxbx), nbu=tuple(len(u) for u in stages),
        ng=tuple(n_term if k == N - 1 else 0 for k in range(N + 1)),
        xoff=tuple(x[0] if x else -1 for x in states), uoff=tuple(u[0] if u else -1 for u in stages),
        idxbx=tuple(tuple(i) for i in idxbx), offsets=offsets, size=size,
        held=tuple(tuple(int(i in set(slacks)) for i in u) for u in stages), held_rows=held_rows,
        decoupled=bool(decoupled))
    for k in range(N + 1):   # the driver copies each stage's states and inputs as one run of w
        for run in (states[k], stages[k]):
            if run and run != list(range(run[0], run[0] + len(run))):
                raise RuntimeError(f'{ocp.name}: stage {k} is not contiguous in the decision vector')
    return ca.Function(name, [w, ocp.P], [ca.vertcat(*parts), J]), layout


class NativeRTI:
    """The driver in a loaded library: one HPIPM workspace per instance (``rti_create``), solved
    on bound numpy buffers. ``fn`` is the stage-data function's name in that library."""

    def __init__(self, library: str, fn: str, layout: StageLayout, nv: int, np_: int):
        lib = ctypes.CDLL(library)
        self._create, self._free = getattr(lib, f'{fn}_rti_create'), getattr(lib, f'{fn}_rti_free')
        self._solve, self._set_qp = getattr(lib, f'{fn}_rti_solve'), getattr(lib, f'{fn}_rti_set_qp')
        self._create.restype, self._create.argtypes = ctypes.c_void_p, [ctypes.c_void_p]
        self._free.argtypes = [ctypes.c_void_p]
        self._set_uc = getattr(lib, f'{fn}_rti_set_unconstrained')
        self._set_uc.restype, self._set_uc.argtypes = ctypes.c_int, [ctypes.c_void_p, ctypes.c_int, ctypes.c_int]
        self._shift = getattr(lib, f'{fn}_rti_shift')
        self._shift.restype = None
        self._shift.argtypes = [ctypes.c_int] + [ctypes.c_void_p] * 5
        self._set_qp.restype = ctypes.c_int
        self._set_qp.argtypes = [ctypes.c_void_p, ctypes.c_int, ctypes.c_int, ctypes.c_int, ctypes.c_double]
        self._solve.restype = ctypes.c_int
        self._solve.argtypes = [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_void_p, ctypes.c_int, ctypes.c_int,
                                ctypes.c_int, ctypes.c_double, ctypes.c_double, ctypes.c_void_p]
        self._lib, self.layout, self._args = lib, layout, (library, fn, layout, nv, np_)
        self._packed = layout.packed(nv, np_)
        self._h = self._create(self._packed.ctypes.data)
        if not self._h:
            raise RuntimeError(f'{fn}: the HPIPM workspace could not be created')
        self.P, self.w, self.info = np.zeros(np_), np.zeros(nv), np.zeros(len(INFO))
        self.w_last = np.zeros(nv)       # the last solution, what the warm start shifts
        self._ptr = (self.P.ctypes.data, self.w.ctypes.data, self.info.ctypes.data, self.w_last.ctypes.data)
        self.configure(0, *FAST)
        self.configure(1, *ROBUST)
        self._uc = layout.decoupled

    def clone(self) -> NativeRTI:
        """A new workspace on the same library (the QP modes at their defaults)."""
        return NativeRTI(*self._args)

    def configure(self, slot: int, mode: str, iter_max: int, res_m_max: float | None) -> None:
        """The interior point of ``slot`` (0: the fast mode, 1: the retry; ``iter_max = 0``: no retry)."""
        tol = -1.0 if res_m_max is None else float(res_m_max)
        if self._set_qp(self._h, int(slot), MODES[mode], int(iter_max), tol) != 0:
            raise RuntimeError('the HPIPM workspace could not be rebuilt')

    def shifted(self, shift_map) -> np.ndarray:
        """``self.w`` = the last solution (``w_last``) moved along ``shift_map`` (``shift_map_arrays``)."""
        self._shift(self.w.size, *shift_map[3], self._ptr[3], self._ptr[1])
        return self.w

    @staticmethod
    def shift_map_arrays(ia, ib, a) -> tuple:
        """``nlp.shift_map``'s arrays as the driver reads them (int32, int32, float64) and their
        addresses (kept alive by the tuple)."""
        arrays = (np.ascontiguousarray(ia, dtype=np.int32), np.ascontiguousarray(ib, dtype=np.int32),
                  np.ascontiguousarray(a, dtype=float))
        return arrays + (tuple(x.ctypes.data for x in arrays),)

    @property
    def unconstrained(self) -> bool:
        """Whether each QP is first solved without its inequalities (kept where it is the optimum)."""
        return self._uc

    @unconstrained.setter
    def unconstrained(self, on: bool) -> None:
        if self._set_uc(self._h, int(bool(on)), int(self.layout.decoupled)) != 0:
            raise ValueError('the unconstrained first try is not exact for this problem (coupled slacks)')
        self._uc = bool(on)

    def solve(self, budget: int, cold: bool, cap: int, tol: float, time_s: float) -> dict:
        """Iterate from ``self.w`` with the parameters in ``self.P`` (both written by the caller);
        ``self.w`` holds the result. ``budget`` iterations at most (more up to ``cap`` while
        ``time_s`` allows, unless ``cold``), fewer once a step is below ``tol``."""
        P, w, info, last = self._ptr
        self._solve(self._h, P, w, int(budget), int(cold), int(cap), float(tol), float(time_s), info)
        np.copyto(self.w_last, self.w)
        return dict(zip(INFO, self.info.tolist()))

    def __del__(self):
        h, self._h = getattr(self, '_h', None), None
        if h:
            self._free(h)


#: the driver; ``STAGE`` is the stage-data function's C name (prefix of the driver's symbols)
DRIVER_C = r'''
/* ---- quad_psmc: the real-time iteration on HPIPM's OCP QP interface (controllers/ocp/hpipm.py) ---- */
#include <hpipm_d_ocp_qp_ipm.h>
#include <hpipm_d_ocp_qp_dim.h>
#include <hpipm_d_ocp_qp.h>
#include <hpipm_d_ocp_qp_sol.h>
#include <stdlib.h>
#include <string.h>
#include <math.h>
#include <time.h>

#define RTI_CAT2(a, b) a ## b
#define RTI_CAT(a, b) RTI_CAT2(a, b)
#define RTI_FN(x) RTI_CAT(STAGE, x)
#define RTI_OFF(o) ((o) >= 0 ? (o) : 0)    /* a stage without states or inputs has offset -1 */
#define RTI_INF_HALF 5e5                      /* a side beyond this is infinite (INF_QP = 1e6) */

enum { F_A, F_B, F_b, F_Q, F_S, F_R, F_q, F_r, F_lbx, F_ubx, F_lbu, F_ubu, F_C, F_D, F_lg, F_ug, N_FIELDS };

typedef struct {
  int N, nv, np, nq, nx0;
  int *nx, *nu, *nbx, *nbu, *ng, *ns, *xoff, *uoff, *off, *idxbx_all, *idxbu_all;
  int **idxbx, **idxbu;
  double *q, J, *wlin, *d;
  const casadi_real **cas_arg; casadi_real **cas_res; casadi_int *cas_iw; casadi_real *cas_w;
  void *dim_mem, *qp_mem, *sol_mem, *arg_mem[2], *ws_mem[2];
  struct d_ocp_qp_dim dim; struct d_ocp_qp qp; struct d_ocp_qp_sol sol;
  struct d_ocp_qp_ipm_arg arg[2]; struct d_ocp_qp_ipm_ws ws[2];
  int use[2];
  /* the first try of each QP: an active set guessed (none, or the band rows of slacks that were
     positive), solved as an unconstrained QP without the held inputs (fix: PSMC's slacks) */
  int uc, *fix, *ucz, *nuf, *hrows, *act, *side;
  double *G, *a, *T, *Rr, *Sr, *Qr, *rr, *qr;
  void *uc_dim_mem, *uc_qp_mem, *uc_sol_mem, *uc_arg_mem, *uc_ws_mem;
  struct d_ocp_qp_dim uc_dim; struct d_ocp_qp uc_qp; struct d_ocp_qp_sol uc_sol;
  struct d_ocp_qp_ipm_arg uc_arg; struct d_ocp_qp_ipm_ws uc_ws;
} rti_t;

static double rti_now(void) {
  struct timespec t;
  clock_gettime(CLOCK_MONOTONIC, &t);
  return (double) t.tv_sec + 1e-9 * (double) t.tv_nsec;
}

static int *rti_ints(const int **src, int n) {
  int *out = (int *) malloc(sizeof(int) * (n > 0 ? n : 1));
  if (out && n > 0) memcpy(out, *src, sizeof(int) * n);
  *src += n;
  return out;
}

CASADI_SYMBOL_EXPORT void RTI_FN(_rti_free)(void *h) {
  rti_t *s = (rti_t *) h;
  int i;
  if (!s) return;
  free(s->nx); free(s->nu); free(s->nbx); free(s->nbu); free(s->ng); free(s->ns); free(s->xoff);
  free(s->uoff); free(s->off); free(s->idxbx_all); free(s->idxbu_all); free(s->idxbx); free(s->idxbu);
  free(s->q); free(s->wlin); free(s->d);
  free((void *) s->cas_arg); free(s->cas_res); free(s->cas_iw); free(s->cas_w);
  free(s->dim_mem); free(s->qp_mem); free(s->sol_mem);
  for (i = 0; i < 2; ++i) { free(s->arg_mem[i]); free(s->ws_mem[i]); }
  free(s->fix); free(s->ucz); free(s->nuf); free(s->hrows); free(s->act); free(s->side);
  free(s->G); free(s->a); free(s->T); free(s->Rr); free(s->Sr); free(s->Qr); free(s->rr); free(s->qr);
  free(s->uc_dim_mem); free(s->uc_qp_mem); free(s->uc_sol_mem); free(s->uc_arg_mem); free(s->uc_ws_mem);
  free(s);
}

/* (Re)build the interior point of slot i: mode, iteration cap, res_m_max (< 0: the mode's own). */
CASADI_SYMBOL_EXPORT int RTI_FN(_rti_set_qp)(void *h, int i, int mode, int iter_max, double res_m_max) {
  rti_t *s = (rti_t *) h;
  free(s->arg_mem[i]); free(s->ws_mem[i]);
  s->arg_mem[i] = s->ws_mem[i] = NULL;
  s->use[i] = iter_max > 0;
  if (!s->use[i]) return 0;
  s->arg_mem[i] = malloc(d_ocp_qp_ipm_arg_memsize(&s->dim));
  if (!s->arg_mem[i]) return 1;
  d_ocp_qp_ipm_arg_create(&s->dim, &s->arg[i], s->arg_mem[i]);
  d_ocp_qp_ipm_arg_set_default((enum hpipm_mode) mode, &s->arg[i]);
  d_ocp_qp_ipm_arg_set_iter_max(&iter_max, &s->arg[i]);
  if (res_m_max >= 0) d_ocp_qp_ipm_arg_set_tol_comp(&res_m_max, &s->arg[i]);
  s->ws_mem[i] = malloc(d_ocp_qp_ipm_ws_memsize(&s->dim, &s->arg[i]));
  if (!s->ws_mem[i]) return 1;
  d_ocp_qp_ipm_ws_create(&s->dim, &s->arg[i], &s->ws[i], s->ws_mem[i]);
  return 0;
}

CASADI_SYMBOL_EXPORT void *RTI_FN(_rti_create)(const int *L) {
  rti_t *s = (rti_t *) calloc(1, sizeof(rti_t));
  casadi_int sz_arg, sz_res, sz_iw, sz_w;
  int k, n1, nbx_tot = 0, nbu_tot = 0, o;
  if (!s) return NULL;
  s->N = L[0]; s->nv = L[1]; s->np = L[2]; s->nq = L[3]; s->nx0 = L[4]; s->uc = L[5];
  L += 6;
  n1 = s->N + 1;
  s->nx = rti_ints(&L, n1); s->nu = rti_ints(&L, n1); s->nbx = rti_ints(&L, n1); s->nbu = rti_ints(&L, n1);
  s->ng = rti_ints(&L, n1); s->xoff = rti_ints(&L, n1); s->uoff = rti_ints(&L, n1);
  s->ns = (int *) calloc(n1, sizeof(int));
  for (k = 0; k < n1; ++k) { nbx_tot += s->nbx[k]; nbu_tot += s->nbu[k]; }
  s->idxbx_all = rti_ints(&L, nbx_tot);
  s->idxbu_all = (int *) malloc(sizeof(int) * (nbu_tot > 0 ? nbu_tot : 1));
  s->off = rti_ints(&L, N_FIELDS * n1);
  s->fix = rti_ints(&L, nbu_tot);
  s->hrows = rti_ints(&L, 2 * nbu_tot);
  s->ucz = (int *) calloc(n1, sizeof(int));
  s->nuf = (int *) calloc(n1, sizeof(int));
  s->act = (int *) calloc(nbu_tot > 0 ? nbu_tot : 1, sizeof(int));
  s->side = (int *) calloc(nbu_tot > 0 ? nbu_tot : 1, sizeof(int));
  {
    int nu_max = 1, nx_max = 1, i;
    for (k = 0, o = 0; k < n1; o += s->nu[k], ++k) {
      for (i = 0; i < s->nu[k]; ++i) s->nuf[k] += !s->fix[o + i];
      if (s->nu[k] > nu_max) nu_max = s->nu[k];
      if (s->nx[k] > nx_max) nx_max = s->nx[k];
    }
    s->G = (double *) calloc(nu_max * (nu_max + nx_max), sizeof(double));
    s->T = (double *) calloc(nu_max * (nu_max + nx_max), sizeof(double));
    s->a = (double *) calloc(nu_max, sizeof(double));
    s->Rr = (double *) calloc(nu_max * nu_max, sizeof(double));
    s->Sr = (double *) calloc(nu_max * nx_max, sizeof(double));
    s->Qr = (double *) calloc(nx_max * nx_max, sizeof(double));
    s->rr = (double *) calloc(nu_max, sizeof(double));
    s->qr = (double *) calloc(nx_max, sizeof(double));
  }
  s->idxbx = (int **) malloc(sizeof(int *) * n1);
  s->idxbu = (int **) malloc(sizeof(int *) * n1);
  s->q = (double *) malloc(sizeof(double) * s->nq);
  s->wlin = (double *) malloc(sizeof(double) * s->nv);
  s->d = (double *) calloc(s->nv, sizeof(double));
  RTI_FN(_work)(&sz_arg, &sz_res, &sz_iw, &sz_w);
  s->cas_arg = (const casadi_real **) malloc(sizeof(void *) * (sz_arg > 2 ? sz_arg : 2));
  s->cas_res = (casadi_real **) malloc(sizeof(void *) * (sz_res > 2 ? sz_res : 2));
  s->cas_iw = (casadi_int *) malloc(sizeof(casadi_int) * (sz_iw > 0 ? sz_iw : 1));
  s->cas_w = (casadi_real *) malloc(sizeof(casadi_real) * (sz_w > 0 ? sz_w : 1));
  if (!s->nx || !s->ns || !s->off || !s->idxbx || !s->idxbu || !s->q || !s->wlin || !s->d || !s->cas_w
      || !s->fix || !s->hrows || !s->ucz || !s->nuf || !s->act || !s->side || !s->G || !s->T || !s->a
      || !s->Rr || !s->Sr || !s->Qr || !s->rr || !s->qr) {
    RTI_FN(_rti_free)(s);
    return NULL;
  }
  for (k = 0, o = 0; k < n1; o += s->nbx[k], ++k) s->idxbx[k] = s->idxbx_all + o;
  for (k = 0, o = 0; k < n1; o += s->nbu[k], ++k) {
    int i;
    s->idxbu[k] = s->idxbu_all + o;
    for (i = 0; i < s->nbu[k]; ++i) s->idxbu[k][i] = i;
  }
  s->dim_mem = malloc(d_ocp_qp_dim_memsize(s->N));
  d_ocp_qp_dim_create(s->N, &s->dim, s->dim_mem);
  d_ocp_qp_dim_set_all(s->nx, s->nu, s->nbx, s->nbu, s->ng, s->ns, &s->dim);
  s->qp_mem = malloc(d_ocp_qp_memsize(&s->dim));
  d_ocp_qp_create(&s->dim, &s->qp, s->qp_mem);
  s->sol_mem = malloc(d_ocp_qp_sol_memsize(&s->dim));
  d_ocp_qp_sol_create(&s->dim, &s->sol, s->sol_mem);
  for (k = 0; k < n1; ++k) {
    if (s->nbx[k]) d_ocp_qp_set_idxbx(k, s->idxbx[k], &s->qp);
    if (s->nbu[k]) d_ocp_qp_set_idxbu(k, s->idxbu[k], &s->qp);
  }
  /* the unconstrained QP: same stages, no bounds, no general rows (HPIPM solves it by one Riccati
     recursion, no interior point) */
  s->uc_dim_mem = malloc(d_ocp_qp_dim_memsize(s->N));
  d_ocp_qp_dim_create(s->N, &s->uc_dim, s->uc_dim_mem);
  d_ocp_qp_dim_set_all(s->nx, s->nuf, s->ucz, s->ucz, s->ucz, s->ucz, &s->uc_dim);
  s->uc_qp_mem = malloc(d_ocp_qp_memsize(&s->uc_dim));
  d_ocp_qp_create(&s->uc_dim, &s->uc_qp, s->uc_qp_mem);
  s->uc_sol_mem = malloc(d_ocp_qp_sol_memsize(&s->uc_dim));
  d_ocp_qp_sol_create(&s->uc_dim, &s->uc_sol, s->uc_sol_mem);
  s->uc_arg_mem = malloc(d_ocp_qp_ipm_arg_memsize(&s->uc_dim));
  d_ocp_qp_ipm_arg_create(&s->uc_dim, &s->uc_arg, s->uc_arg_mem);
  d_ocp_qp_ipm_arg_set_default(SPEED_ABS, &s->uc_arg);
  s->uc_ws_mem = malloc(d_ocp_qp_ipm_ws_memsize(&s->uc_dim, &s->uc_arg));
  d_ocp_qp_ipm_ws_create(&s->uc_dim, &s->uc_arg, &s->uc_ws, s->uc_ws_mem);
  return s;
}

#define RTI_AT(F) (s->off[F * (s->N + 1) + k] >= 0 ? s->q + s->off[F * (s->N + 1) + k] : NULL)

/* The active set guessed for the held inputs: -1 at their lower bound, else the band row (side: 1
   upper, 0 lower) they make active. warm: a held input that is positive at the linearisation point
   keeps its row active (the one of its rows whose finite side is nearest), else none is active. */
static void rti_guess(rti_t *s, int warm) {
  int k, i, c, fb, n1 = s->N + 1;
  for (k = 0, fb = 0; k < n1; fb += s->nu[k], ++k) {
    const double *lg = RTI_AT(F_lg), *ug = RTI_AT(F_ug);
    for (i = 0; i < s->nu[k]; ++i) {
      double best = 0;
      if (!s->fix[fb + i]) continue;
      s->act[fb + i] = -1;
      if (!warm || !(s->wlin[s->uoff[k] + i] > 0)) continue;
      for (c = 0; c < 2; ++c) {
        int r = s->hrows[2 * (fb + i) + c], up;
        if (r < 0) continue;
        for (up = 0; up < 2; ++up) {
          double b = up ? ug[r] : lg[r];
          if (fabs(b) >= RTI_INF_HALF) continue;
          if (s->act[fb + i] < 0 || fabs(b) < best) { s->act[fb + i] = r; s->side[fb + i] = up; best = fabs(b); }
        }
      }
    }
  }
}

/* Stage k's held inputs as d_held = a + G z, z = [free inputs; states] (s->G: n_held x nz, row-major),
   and the stage's reduced blocks (s->Rr, Sr, Qr, rr, qr) with them substituted into its cost. */
static void rti_reduce(rti_t *s, int k, int fb) {
  int nu = s->nu[k], nf = s->nuf[k], nh = nu - nf, nx = s->nx[k], ng = s->ng[k], nz = nf + nx, h, g, c, j;
  const double *R = RTI_AT(F_R), *S = RTI_AT(F_S), *Q = RTI_AT(F_Q), *r = RTI_AT(F_r), *q = RTI_AT(F_q);
  const double *C = RTI_AT(F_C), *D = RTI_AT(F_D), *lg = RTI_AT(F_lg), *ug = RTI_AT(F_ug), *lbu = RTI_AT(F_lbu);
  double *G = s->G, *a = s->a, *T = s->T;
  for (h = 0; h < nh; ++h) {
    int i = nf + h, row = s->act[fb + i];
    for (c = 0; c < nz; ++c) G[h * nz + c] = 0;
    if (row < 0) { a[h] = lbu[i]; continue; }
    {
      double dl = D[row + i * ng], b = s->side[fb + i] ? ug[row] : lg[row];
      a[h] = b / dl;
      for (j = 0; j < nf; ++j) G[h * nz + j] = -D[row + j * ng] / dl;
      for (j = 0; j < nx; ++j) G[h * nz + nf + j] = -C[row + j * ng] / dl;
    }
  }
  /* T = R_hh G; v = R_hh a + r_h (in s->rr's tail scratch: rr[nf..]) */
  for (h = 0; h < nh; ++h) {
    double v = r[nf + h];
    for (c = 0; c < nz; ++c) {
      double t = 0;
      for (g = 0; g < nh; ++g) t += R[(nf + h) + (nf + g) * nu] * G[g * nz + c];
      T[h * nz + c] = t;
    }
    for (g = 0; g < nh; ++g) v += R[(nf + h) + (nf + g) * nu] * a[g];
    s->rr[nf + h] = v;
  }
  for (c = 0; c < nz; ++c) {          /* z-gradient and z-Hessian: + G' v, + G' T */
    double gv = c < nf ? r[c] : q[c - nf];
    for (h = 0; h < nh; ++h) gv += G[h * nz + c] * s->rr[nf + h];
    if (c < nf) s->rr[c] = gv; else s->qr[c - nf] = gv;
    for (j = 0; j < nz; ++j) {
      double hv;
      if (c < nf && j < nf) hv = R[c + j * nu];
      else if (c < nf) hv = S ? S[c + (j - nf) * nu] : 0;
      else if (j >= nf) hv = Q[(c - nf) + (j - nf) * nx];
      else continue;                  /* the S' part: only S (nf x nx) goes to HPIPM */
      for (h = 0; h < nh; ++h) hv += G[h * nz + c] * T[h * nz + j];
      if (c < nf && j < nf) s->Rr[c + j * nf] = hv;
      else if (c < nf) s->Sr[c + (j - nf) * nf] = hv;
      else s->Qr[(c - nf) + (j - nf) * nx] = hv;
    }
  }
}

/* The stage blocks into the unconstrained QP, the held inputs substituted (rti_reduce). */
static void rti_uc_load(rti_t *s) {
  int k, fb, n1 = s->N + 1;
  for (k = 0, fb = 0; k < n1; fb += s->nu[k], ++k) {
    int held = s->nuf[k] < s->nu[k];
    if (held) rti_reduce(s, k, fb);
    if (RTI_AT(F_A)) d_ocp_qp_set_A(k, (double *) RTI_AT(F_A), &s->uc_qp);
    if (RTI_AT(F_B) && s->nuf[k]) d_ocp_qp_set_B(k, (double *) RTI_AT(F_B), &s->uc_qp);   /* free columns first */
    if (RTI_AT(F_b)) d_ocp_qp_set_b(k, (double *) RTI_AT(F_b), &s->uc_qp);
    if (RTI_AT(F_Q)) d_ocp_qp_set_Q(k, held ? s->Qr : (double *) RTI_AT(F_Q), &s->uc_qp);
    if (RTI_AT(F_q)) d_ocp_qp_set_q(k, held ? s->qr : (double *) RTI_AT(F_q), &s->uc_qp);
    if (!s->nuf[k]) continue;
    if (RTI_AT(F_S)) d_ocp_qp_set_S(k, held ? s->Sr : (double *) RTI_AT(F_S), &s->uc_qp);
    d_ocp_qp_set_R(k, held ? s->Rr : (double *) RTI_AT(F_R), &s->uc_qp);
    d_ocp_qp_set_r(k, held ? s->rr : (double *) RTI_AT(F_r), &s->uc_qp);
  }
}

/* Whether s->d satisfies every bound and general row (an active row's active side by construction)
   and the multipliers of the guessed active set are >= 0: then it is the full QP's optimum (KKT). */
static int rti_uc_check(rti_t *s) {
  int k, i, j, n1 = s->N + 1, fb;
  for (k = 0, fb = 0; k < n1; fb += s->nu[k], ++k) {
    double *du = s->d + RTI_OFF(s->uoff[k]), *dx = s->d + RTI_OFF(s->xoff[k]);
    const double *lbu = RTI_AT(F_lbu), *ubu = RTI_AT(F_ubu), *lbx = RTI_AT(F_lbx), *ubx = RTI_AT(F_ubx);
    const double *C = RTI_AT(F_C), *D = RTI_AT(F_D), *lg = RTI_AT(F_lg), *ug = RTI_AT(F_ug);
    const double *R = RTI_AT(F_R), *S = RTI_AT(F_S), *r = RTI_AT(F_r);
    int nu = s->nu[k], nx = s->nx[k], ng = s->ng[k];
    for (i = 0; i < nu; ++i) {
      int held_at_bound = s->fix[fb + i] && s->act[fb + i] < 0;
      if (!held_at_bound && !(du[i] >= lbu[i] && du[i] <= ubu[i])) return 0;
    }
    for (i = 0; i < s->nbx[k]; ++i) {
      double v = dx[s->idxbx[k][i]];
      if (!(v >= lbx[i] && v <= ubx[i])) return 0;
    }
    for (i = 0; i < ng; ++i) {
      double v = 0;
      int m, skip_lo = 0, skip_up = 0;
      for (m = 0; m < nu; ++m) if (s->fix[fb + m] && s->act[fb + m] == i) {
        if (s->side[fb + m]) skip_up = 1; else skip_lo = 1;
      }
      for (j = 0; j < nx; ++j) v += C[i + j * ng] * dx[j];
      for (j = 0; j < nu; ++j) v += D[i + j * ng] * du[j];
      if (!(skip_lo || v >= lg[i]) || !(skip_up || v <= ug[i])) return 0;
    }
    for (i = 0; i < nu; ++i) {     /* the held inputs' multipliers: of their bound, or of their row */
      double f;
      if (!s->fix[fb + i]) continue;
      f = r[i];
      for (j = 0; j < nu; ++j) f += R[i + j * nu] * du[j];
      if (S) for (j = 0; j < nx; ++j) f += S[i + j * nu] * dx[j];
      if (s->act[fb + i] >= 0) {
        double dl = D[s->act[fb + i] + i * ng];
        f = s->side[fb + i] ? -f / dl : f / dl;
      }
      if (!(f >= 0)) return 0;
    }
  }
  return 1;
}

/* The unconstrained QP of one guess solved (one Riccati recursion) and the held inputs recovered.
   0: HPIPM failed. */
static int rti_uc_solve(rti_t *s) {
  int k, h, c, n1 = s->N + 1, status = -1, fb;
  rti_uc_load(s);
  d_ocp_qp_ipm_solve(&s->uc_qp, &s->uc_sol, &s->uc_arg, &s->uc_ws);
  d_ocp_qp_ipm_get_status(&s->uc_ws, &status);
  if (status != 0) return 0;
  for (k = 0, fb = 0; k < n1; fb += s->nu[k], ++k) {
    double *du = s->d + RTI_OFF(s->uoff[k]), *dx = s->d + RTI_OFF(s->xoff[k]);
    int nf = s->nuf[k], nh = s->nu[k] - nf, nz = nf + s->nx[k];
    if (nf) d_ocp_qp_sol_get_u(k, &s->uc_sol, du);
    if (s->nx[k]) d_ocp_qp_sol_get_x(k, &s->uc_sol, dx);
    if (!nh) continue;
    rti_reduce(s, k, fb);            /* G, a of this stage again (s->G is shared between stages) */
    for (h = 0; h < nh; ++h) {
      double v = s->a[h];
      for (c = 0; c < nz; ++c) v += s->G[h * nz + c] * (c < nf ? du[c] : dx[c - nf]);
      du[nf + h] = v;
    }
  }
  return 1;
}

/* The row value C dx + D du of stage k's general row i, and the held input i's multiplier (of its
   bound, or of its active row) at s->d. */
static double rti_row(rti_t *s, int k, int i) {
  int j, nx = s->nx[k], nu = s->nu[k], ng = s->ng[k];
  const double *C = RTI_AT(F_C), *D = RTI_AT(F_D), *du = s->d + RTI_OFF(s->uoff[k]), *dx = s->d + RTI_OFF(s->xoff[k]);
  double v = 0;
  for (j = 0; j < nx; ++j) v += C[i + j * ng] * dx[j];
  for (j = 0; j < nu; ++j) v += D[i + j * ng] * du[j];
  return v;
}

/* After a rejected try: a held input whose slack went below its bound leaves its row; a held input at
   its bound whose row is violated makes that row active on the violated side. 1: the guess changed. */
static int rti_update_guess(rti_t *s) {
  int k, i, c, fb, n1 = s->N + 1, changed = 0;
  for (k = 0, fb = 0; k < n1; fb += s->nu[k], ++k) {
    const double *lbu = RTI_AT(F_lbu), *lg = RTI_AT(F_lg), *ug = RTI_AT(F_ug);
    const double *du = s->d + RTI_OFF(s->uoff[k]);
    for (i = 0; i < s->nu[k]; ++i) {
      if (!s->fix[fb + i]) continue;
      if (s->act[fb + i] >= 0) {
        if (!(du[i] >= lbu[i])) { s->act[fb + i] = -1; changed = 1; }
        continue;
      }
      for (c = 0; c < 2; ++c) {
        int r = s->hrows[2 * (fb + i) + c];
        double v;
        if (r < 0) continue;
        v = rti_row(s, k, r);
        if (v > ug[r] || v < lg[r]) {
          s->act[fb + i] = r;
          s->side[fb + i] = v > ug[r];
          changed = 1;
          break;
        }
      }
    }
  }
  return changed;
}

/* The QP's optimum from a guessed active set, kept only if rti_uc_check accepts it: the warm-start
   guess, corrected up to RTI_GUESSES times from what the rejected tries show. 1: s->d holds it. */
#define RTI_GUESSES 2
static int rti_unconstrained(rti_t *s) {
  int t;
  rti_guess(s, 1);
  for (t = 0; t < RTI_GUESSES; ++t) {
    if (!rti_uc_solve(s)) return 0;
    if (rti_uc_check(s)) return 1;
    if (!rti_update_guess(s)) return 0;
  }
  return 0;
}
#undef RTI_AT

/* The unconstrained first try on (1) or off (0); refused (returns 1) where it would not be exact. */
CASADI_SYMBOL_EXPORT int RTI_FN(_rti_set_unconstrained)(void *h, int on, int allowed) {
  rti_t *s = (rti_t *) h;
  if (on && !allowed) return 1;
  s->uc = on;
  return 0;
}

/* dst = src moved along a shift map: dst[i] = src[ia[i]] (1 - a[i]) + src[ib[i]] a[i] (nlp.shift_map). */
CASADI_SYMBOL_EXPORT void RTI_FN(_rti_shift)(int n, const int *ia, const int *ib, const double *a, const double *src,
                                             double *dst) {
  int i;
  for (i = 0; i < n; ++i) dst[i] = src[ia[i]] * (1 - a[i]) + src[ib[i]] * a[i];
}

/* The stage blocks in s->q into HPIPM's QP. */
static void rti_load(rti_t *s) {
  int k, n1 = s->N + 1;
  const int *o = s->off;
  double *q = s->q;
#define RTI_SET(F, fn) if (o[F * n1 + k] >= 0) fn(k, q + o[F * n1 + k], &s->qp)
  for (k = 0; k < n1; ++k) {
    RTI_SET(F_A, d_ocp_qp_set_A); RTI_SET(F_B, d_ocp_qp_set_B); RTI_SET(F_b, d_ocp_qp_set_b);
    RTI_SET(F_Q, d_ocp_qp_set_Q); RTI_SET(F_S, d_ocp_qp_set_S); RTI_SET(F_R, d_ocp_qp_set_R);
    RTI_SET(F_q, d_ocp_qp_set_q); RTI_SET(F_r, d_ocp_qp_set_r);
    RTI_SET(F_lbx, d_ocp_qp_set_lbx); RTI_SET(F_ubx, d_ocp_qp_set_ubx);
    RTI_SET(F_lbu, d_ocp_qp_set_lbu); RTI_SET(F_ubu, d_ocp_qp_set_ubu);
    RTI_SET(F_C, d_ocp_qp_set_C); RTI_SET(F_D, d_ocp_qp_set_D);
    RTI_SET(F_lg, d_ocp_qp_set_lg); RTI_SET(F_ug, d_ocp_qp_set_ug);
  }
#undef RTI_SET
}

static int rti_qp(rti_t *s, int i, int *iters) {
  int status = -1, it = 0;
  d_ocp_qp_ipm_solve(&s->qp, &s->sol, &s->arg[i], &s->ws[i]);
  d_ocp_qp_ipm_get_status(&s->ws[i], &status);
  d_ocp_qp_ipm_get_iter(&s->ws[i], &it);
  *iters += it;
  return status == 0;
}

/* One SQP step at w (in place): 1 QP solved, 0 QP failed (step not taken), -1 evaluation error. */
static int rti_iterate(rti_t *s, const double *P, double *w, int *n_qp, int *retries, int *n_uc, double *step) {
  int k, i, ok, uc = 0;
  double m = 0;
  memcpy(s->wlin, w, sizeof(double) * s->nv);
  memcpy(s->wlin, P, sizeof(double) * s->nx0);     /* x_0 = the measured state */
  s->cas_arg[0] = s->wlin; s->cas_arg[1] = P;
  s->cas_res[0] = s->q; s->cas_res[1] = &s->J;
  if (STAGE(s->cas_arg, s->cas_res, s->cas_iw, s->cas_w, 0)) {
    memcpy(w, s->wlin, sizeof(double) * s->nv);
    return -1;
  }
  if (s->uc) uc = rti_unconstrained(s);
  *n_uc += uc;
  if (!uc) {
    rti_load(s);
    ok = rti_qp(s, 0, n_qp);
    if (!ok && s->use[1]) {
      ok = rti_qp(s, 1, n_qp);
      *retries += ok;
    }
    if (!ok) {
      memcpy(w, s->wlin, sizeof(double) * s->nv);
      return 0;
    }
    for (k = 0; k <= s->N; ++k) {
      if (s->nu[k]) d_ocp_qp_sol_get_u(k, &s->sol, s->d + RTI_OFF(s->uoff[k]));
      if (s->nx[k]) d_ocp_qp_sol_get_x(k, &s->sol, s->d + RTI_OFF(s->xoff[k]));
    }
  }
  for (i = 0; i < s->nv; ++i) {
    double a = fabs(s->d[i]);
    if (a > m || a != a) m = a;    /* a NaN step is the largest */
    w[i] = s->wlin[i] + s->d[i];
  }
  *step = m;
  return 1;
}

/* rti.RTISolver.solve: budget iterations at most (more, up to cap, while another of the mean length
   still ends within time_s of the start, unless cold), stopping once a step is <= tol.
   info = [ok, iterations, qp_iterations, step (NaN: not needed), cost at the last linearisation,
           robust retries, seconds, evaluation error, QPs solved without the interior point]. */
CASADI_SYMBOL_EXPORT int RTI_FN(_rti_solve)(void *h, const double *P, double *w, int budget, int cold, int cap,
                                            double tol, double time_s, double *info) {
  rti_t *s = (rti_t *) h;
  double t0 = rti_now(), step = NAN, d = NAN;
  int it = 0, qp_it = 0, retries = 0, n_uc = 0, ok = 0, more;
  while (1) {
    ok = rti_iterate(s, P, w, &qp_it, &retries, &n_uc, &d);
    it++;
    more = ok == 1 && it < budget;
    if (ok == 1 && !more && !cold && time_s > 0 && it < cap) {
      double elapsed = rti_now() - t0;
      more = elapsed * (it + 1) / it <= time_s;
    }
    if (!more) break;
    step = d;
    if (step <= tol) break;
  }
  info[0] = ok == 1; info[1] = it; info[2] = qp_it; info[3] = step; info[4] = s->J;
  info[5] = retries; info[6] = rti_now() - t0; info[7] = ok < 0; info[8] = n_uc;
  return ok == 1 ? 0 : 1;
}
'''


def driver_source(fn: str) -> str:
    """The driver for the stage-data function ``fn`` (appended to the generated C of that function)."""
    return f'\n#define STAGE {fn}\n' + DRIVER_C
