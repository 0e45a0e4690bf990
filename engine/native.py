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

_DRIVER = r"""
#include <stdlib.h>
#include <string.h>

/* Run n ticks from state S (updated in place). k0: first tick index; W: noise, column-major
   (nW x n); logs: (nL x n) column-major; states: (nS x n) or NULL. Returns 0, or the 1-based
   tick at which the tick function failed. */
CASADI_SYMBOL_EXPORT int coordsim_run(casadi_real* S, casadi_int nS, double k0, casadi_int n,
                 const casadi_real* W, casadi_int nW, casadi_real* logs, casadi_int nL,
                 casadi_real* states) {
  casadi_int sz_arg, sz_res, sz_iw, sz_w, i;
  const casadi_real** arg; casadi_real** res; casadi_int* iw; casadi_real* w; casadi_real* Snext;
  casadi_real k;
  int flag = 0;
  tick_work(&sz_arg, &sz_res, &sz_iw, &sz_w);
  arg = (const casadi_real**) malloc(sizeof(casadi_real*) * (sz_arg > 3 ? sz_arg : 3));
  res = (casadi_real**) malloc(sizeof(casadi_real*) * (sz_res > 2 ? sz_res : 2));
  iw = (casadi_int*) malloc(sizeof(casadi_int) * (sz_iw > 0 ? sz_iw : 1));
  w = (casadi_real*) malloc(sizeof(casadi_real) * (sz_w > 0 ? sz_w : 1));
  Snext = (casadi_real*) malloc(sizeof(casadi_real) * (nS > 0 ? nS : 1));
  for (i = 0; i < n; ++i) {
    k = (casadi_real) (k0 + (double) i);
    arg[0] = S; arg[1] = &k; arg[2] = nW ? W + i * nW : 0;
    res[0] = Snext; res[1] = logs + i * nL;
    if (tick(arg, res, iw, w, 0)) { flag = (int) (i + 1); break; }
    memcpy(S, Snext, sizeof(casadi_real) * nS);
    if (states) memcpy(states + i * nS, Snext, sizeof(casadi_real) * nS);
  }
  free(arg); free(res); free(iw); free(w); free(Snext);
  return flag;
}
"""

_CACHE: dict[str, "NativeTick"] = {}


def compiler() -> str | None:
    for name in (os.environ.get("CC"), "gcc", "cc"):
        if name and shutil.which(name):
            return shutil.which(name)
    return None


class NativeTick:
    """A compiled tick loop: ``run(S, k0, n, W) -> (S_final, logs, states)``."""

    def __init__(self, lib_path: Path, n_state: int, n_w: int, n_log: int):
        self._lib = ctypes.CDLL(str(lib_path))
        self._path = lib_path
        fn = self._lib.coordsim_run
        dp = ctypes.POINTER(ctypes.c_double)
        ll = ctypes.c_longlong
        fn.argtypes = [dp, ll, ctypes.c_double, ll, dp, ll, dp, ll, dp]
        fn.restype = ctypes.c_int
        self._fn = fn
        self.n_state, self.n_w, self.n_log = n_state, n_w, n_log

    def run(self, S: np.ndarray, k0: int, n: int, W: np.ndarray, keep_states: bool = True):
        dp = ctypes.POINTER(ctypes.c_double)
        S = np.ascontiguousarray(S, dtype=float).copy()
        Wf = np.asfortranarray(W[:, :n], dtype=float) if self.n_w else np.zeros(1)
        logs = np.zeros((self.n_log, n), order="F")
        states = np.zeros((self.n_state, n), order="F") if keep_states else None
        flag = self._fn(S.ctypes.data_as(dp), self.n_state, float(k0), n, Wf.ctypes.data_as(dp), self.n_w,
                        logs.ctypes.data_as(dp) if self.n_log else np.zeros(1).ctypes.data_as(dp), self.n_log,
                        states.ctypes.data_as(dp) if keep_states else None)
        if flag:
            raise RuntimeError(f"tick function failed at tick {k0 + flag - 1}")
        return S, logs, states


def build_native(tick: ca.Function, flags: tuple[str, ...] = ("-O1",)) -> NativeTick:
    """Generate, compile (or reuse) and load the native loop for ``tick(S, k, W) -> (S_next, log)``."""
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
        digest = hashlib.sha256((source + " ".join(flags)).encode()).hexdigest()[:20]
        if digest in _CACHE:
            return _CACHE[digest]
        cache_dir = Path(os.environ.get("COORDSIM_CACHE_DIR")
                         or Path(tempfile.gettempdir()) / f"coordsim-native-{os.getuid()}")
        cache_dir.mkdir(mode=0o700, parents=True, exist_ok=True)
        lib = cache_dir / f"tick_{digest}.so"
        if not lib.exists():
            src = tmp / "tick_all.c"
            src.write_text(source)
            out = tmp / "tick.so"
            proc = subprocess.run([cc, *flags, "-shared", "-fPIC", "-o", str(out), str(src), "-lm"],
                                  capture_output=True, text=True)
            if proc.returncode != 0:
                raise RuntimeError(f"C compilation failed:\n{proc.stderr[-2000:]}")
            os.replace(out, lib)  # atomic: concurrent processes never load a half-written file
        n_state = tick.size1_in(0)
        n_w = tick.size1_in(2)
        n_log = tick.size1_out(1)
        native = NativeTick(lib, n_state, n_w, n_log)
        _CACHE[digest] = native
        return native
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
