"""Native execution of a tick function: CasADi generates C for one tick, a small C driver loops
over ticks, gcc compiles both into a shared library loaded with ctypes.

This avoids building an MX graph of N calls (``mapaccum`` construction grows with N) and runs
the whole horizon at C speed. Compiled libraries are cached per process by the generated
source's hash, so a diagram compiled once can be run many times (other seeds, sweeps).
"""
from __future__ import annotations

import ctypes
import hashlib
import os
import shutil
import subprocess
import tempfile
from pathlib import Path

import casadi as ca
import numpy as np

from .toolchain import cache_dir, cached_library, compiler, store_library

__all__ = ["NativeTick", "build_native", "compiler"]

_DRIVER = r"""
#include <stdlib.h>
#include <string.h>

/* Run n ticks from state S (updated in place) with tunable parameters P. k0: first tick index;
   W: noise, column-major (nW x n); logs: (nL x n) column-major; states: (nS x n) or NULL.
   Returns 0, or the 1-based tick at which the tick function failed (or -1: out of memory). */
static int run_one(casadi_real* S, casadi_int nS, double k0, casadi_int n, const casadi_real* W,
                   casadi_int nW, const casadi_real* P, casadi_real* logs, casadi_int nL,
                   casadi_real* states) {
  casadi_int sz_arg, sz_res, sz_iw, sz_w, i;
  const casadi_real** arg; casadi_real** res; casadi_int* iw; casadi_real* w; casadi_real* Snext;
  casadi_real k;
  int flag = 0;
  tick_work(&sz_arg, &sz_res, &sz_iw, &sz_w);
  arg = (const casadi_real**) malloc(sizeof(casadi_real*) * (sz_arg > 4 ? sz_arg : 4));
  res = (casadi_real**) malloc(sizeof(casadi_real*) * (sz_res > 2 ? sz_res : 2));
  iw = (casadi_int*) malloc(sizeof(casadi_int) * (sz_iw > 0 ? sz_iw : 1));
  w = (casadi_real*) malloc(sizeof(casadi_real) * (sz_w > 0 ? sz_w : 1));
  Snext = (casadi_real*) malloc(sizeof(casadi_real) * (nS > 0 ? nS : 1));
  if (!arg || !res || !iw || !w || !Snext) flag = -1;
  for (i = 0; i < n && !flag; ++i) {
    k = (casadi_real) (k0 + (double) i);
    arg[0] = S; arg[1] = &k; arg[2] = nW ? W + i * nW : 0; arg[3] = P;
    res[0] = Snext; res[1] = logs + i * nL;
    if (tick(arg, res, iw, w, 0)) { flag = (int) (i + 1); break; }
    memcpy(S, Snext, sizeof(casadi_real) * nS);
    if (states) memcpy(states + i * nS, Snext, sizeof(casadi_real) * nS);
  }
  free(arg); free(res); free(iw); free(w); free(Snext);
  return flag;
}

CASADI_SYMBOL_EXPORT int coordsim_run(casadi_real* S, casadi_int nS, double k0, casadi_int n,
                 const casadi_real* W, casadi_int nW, const casadi_real* P, casadi_real* logs,
                 casadi_int nL, casadi_real* states) {
  return run_one(S, nS, k0, n, W, nW, P, logs, nL, states);
}

/* N independent runs of n ticks from t = 0, in parallel when compiled with OpenMP.
   S: (nS x N) initial states, final states on return; P: (nP x N); W: (nW x n x N);
   logs: (nL x n x N); flags: N results of run_one. */
CASADI_SYMBOL_EXPORT void coordsim_batch(casadi_int N, casadi_real* S, casadi_int nS, casadi_int n,
                 const casadi_real* W, casadi_int nW, const casadi_real* P, casadi_int nP,
                 casadi_real* logs, casadi_int nL, int* flags) {
  long long r;
  #pragma omp parallel for schedule(dynamic)
  for (r = 0; r < (long long) N; ++r) {
    flags[r] = run_one(S + r * nS, nS, 0.0, n, nW ? W + r * nW * n : 0, nW, P + r * nP,
                       logs + r * nL * n, nL, 0);
  }
}
"""

_CACHE: dict[str, "NativeTick"] = {}


class NativeTick:
    """A compiled tick loop: ``run(S, k0, n, W) -> (S_final, logs, states)``."""

    def __init__(self, lib_path: Path, n_state: int, n_w: int, n_log: int, n_param: int = 0):
        self._lib = ctypes.CDLL(str(lib_path))
        self._path = lib_path
        fn = self._lib.coordsim_run
        dp = ctypes.POINTER(ctypes.c_double)
        ll = ctypes.c_longlong
        fn.argtypes = [dp, ll, ctypes.c_double, ll, dp, ll, dp, dp, ll, dp]
        fn.restype = ctypes.c_int
        self._fn = fn
        batch = self._lib.coordsim_batch
        batch.argtypes = [ll, dp, ll, ll, dp, ll, dp, ll, dp, ll, ctypes.POINTER(ctypes.c_int)]
        batch.restype = None
        self._batch = batch
        self.n_state, self.n_w, self.n_log, self.n_param = n_state, n_w, n_log, n_param
        self._pid = os.getpid()  # OpenMP is not fork-safe: a forked child must not enter the parallel loop
        self.note: str | None = None  # e.g. that a bad compile cache entry was rebuilt

    def run(self, S: np.ndarray, k0: int, n: int, W: np.ndarray, keep_states: bool = True,
            P: np.ndarray | None = None):
        dp = ctypes.POINTER(ctypes.c_double)
        S = np.ascontiguousarray(S, dtype=float).copy()
        Wf = np.asfortranarray(W[:, :n], dtype=float) if self.n_w else np.zeros(1)
        Pc = np.ascontiguousarray(P if P is not None else np.zeros(self.n_param), dtype=float)
        if Pc.size != self.n_param:
            raise ValueError(f"expected {self.n_param} tunable parameter values, got {Pc.size}")
        Pc = Pc if Pc.size else np.zeros(1)
        logs = np.zeros((self.n_log, n), order="F")
        states = np.zeros((self.n_state, n), order="F") if keep_states else None
        flag = self._fn(S.ctypes.data_as(dp), self.n_state, float(k0), n, Wf.ctypes.data_as(dp), self.n_w,
                        Pc.ctypes.data_as(dp), logs.ctypes.data_as(dp) if self.n_log else np.zeros(1).ctypes.data_as(dp),
                        self.n_log, states.ctypes.data_as(dp) if keep_states else None)
        if flag:
            raise RuntimeError(f"tick function failed at tick {k0 + flag - 1}")
        return S, logs, states

    def run_batch(self, S0: np.ndarray, P: np.ndarray, W: np.ndarray, n: int):
        """N runs from t = 0: S0 (N, nS), P (N, nP), W (N, nW, n) -> (final S (N, nS), logs (N, nL, n), flags)."""
        dp = ctypes.POINTER(ctypes.c_double)
        N = S0.shape[0]
        if os.getpid() != self._pid:  # in a forked process: one run after the other, no OpenMP
            finals, logs, flags = [], [], np.zeros(N, dtype=np.intc)
            for r in range(N):
                try:
                    Sf, lg, _ = self.run(S0[r], 0, n, W[r] if self.n_w else np.zeros((0, n)), keep_states=False,
                                         P=P[r] if self.n_param else None)
                except RuntimeError:
                    Sf, lg = np.full(self.n_state, np.nan), np.full((self.n_log, n), np.nan)
                    flags[r] = 1
                finals.append(Sf)
                logs.append(lg)
            return (np.array(finals).reshape(N, self.n_state), np.array(logs).reshape(N, self.n_log, n), flags)
        S = np.ascontiguousarray(S0, dtype=float).copy()
        Pc = np.ascontiguousarray(P, dtype=float).reshape(N, self.n_param)
        Pp = Pc if Pc.size else np.zeros(1)
        # W[r] is (nW, n) column-major = C-order (n, nW)
        Wc = np.ascontiguousarray(np.transpose(W, (0, 2, 1)), dtype=float) if self.n_w else np.zeros(1)
        logs = np.zeros((N, n, self.n_log))
        flags = np.zeros(N, dtype=np.intc)
        self._batch(N, S.ctypes.data_as(dp), self.n_state, n, Wc.ctypes.data_as(dp), self.n_w,
                    Pp.ctypes.data_as(dp), self.n_param, logs.ctypes.data_as(dp) if self.n_log else np.zeros(1).ctypes.data_as(dp),
                    self.n_log, flags.ctypes.data_as(ctypes.POINTER(ctypes.c_int)))
        return S, np.transpose(logs, (0, 2, 1)), flags


_OPENMP: dict[str, tuple[str, ...]] = {}


def _openmp_flags(cc: str) -> tuple[str, ...]:
    """``-fopenmp`` when the compiler accepts it (the batch driver then runs in parallel).

    The answer is probed by compiling a tiny program once per compiler (its path, size and
    modification time) and kept in the compile cache folder, so that a warm start does not
    pay the probe (about 0.1 s of gcc) in every new process."""
    try:
        st = os.stat(cc)
        key = hashlib.sha256(f"{cc}|{st.st_size}|{st.st_mtime_ns}".encode()).hexdigest()[:20]
    except OSError:
        key = None
    if key in _OPENMP:
        return _OPENMP[key]
    record = None
    if key is not None:
        try:
            record = cache_dir() / f"openmp_{key}.txt"
            answer = record.read_text().strip() if record.exists() else None
        except Exception:  # noqa: BLE001 - an unusable cache only costs the probe
            record, answer = None, None
        if answer in ("yes", "no"):
            _OPENMP[key] = ("-fopenmp",) if answer == "yes" else ()
            return _OPENMP[key]
    with tempfile.TemporaryDirectory() as d:
        src = Path(d) / "t.c"
        src.write_text("int main(void){return 0;}\n")
        ok = subprocess.run([cc, "-fopenmp", "-o", str(Path(d) / "t"), str(src)], capture_output=True).returncode == 0
    _OPENMP[key] = ("-fopenmp",) if ok else ()
    if record is not None:
        try:  # written whole under a temporary name, then renamed into place
            staged = record.with_name(f".{record.name}.{os.getpid()}.tmp")
            staged.write_text("yes\n" if ok else "no\n")
            os.replace(staged, record)
        except OSError:
            pass
    return _OPENMP[key]


def build_native(tick: ca.Function, flags: tuple[str, ...] = ("-O1",)) -> NativeTick:
    """Generate, compile (or reuse) and load the native loop for ``tick(S, k, W, P) -> (S_next, log)``."""
    cc = compiler()
    if cc is None:
        raise RuntimeError("no C compiler (gcc/cc) found")
    tmp = Path(tempfile.mkdtemp(prefix="coordsim-native-"))
    try:
        cg = ca.CodeGenerator("tick_gen.c", {"with_header": False, "prefix": "coordsim_"})
        cg.add(ca.Function("tick", tick.sx_in() if tick.is_a("SXFunction") else tick.mx_in(),
                           tick.call(tick.sx_in() if tick.is_a("SXFunction") else tick.mx_in())))
        cg.generate(str(tmp) + os.sep)
        source = (tmp / "tick_gen.c").read_text() + _DRIVER
        flags = tuple(flags) + _openmp_flags(cc)
        digest = hashlib.sha256((source + " ".join(flags)).encode()).hexdigest()[:20]
        if digest in _CACHE:
            return _CACHE[digest]
        lib = cache_dir() / f"tick_{digest}.so"
        usable, note = cached_library(lib)
        if not usable:
            src = tmp / "tick_all.c"
            src.write_text(source)
            out = tmp / "tick.so"
            proc = subprocess.run([cc, *flags, "-shared", "-fPIC", "-o", str(out), str(src), "-lm"],
                                  capture_output=True, text=True)
            if proc.returncode != 0:
                raise RuntimeError(f"C compilation failed:\n{proc.stderr[-2000:]}")
            store_library(out, lib)  # checksummed; concurrent processes never load a half-written file
        n_state = tick.size1_in(0)
        n_w = tick.size1_in(2)
        n_log = tick.size1_out(1)
        native = NativeTick(lib, n_state, n_w, n_log, tick.size1_in(3))
        native.note = note
        _CACHE[digest] = native
        return native
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
