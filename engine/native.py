"""Native execution of a tick function: CasADi generates C for one tick, a small C driver loops
over ticks, gcc compiles both into a shared library loaded with ctypes.

This avoids building an MX graph of N calls (``mapaccum`` construction grows with N) and runs
the whole horizon at C speed. Compiled libraries are kept in the compile cache folder
(engine/toolchain.py, checksummed) under the hash of their source and flags, and loaded once per
process, so a diagram compiled once can be run many times (other seeds, sweeps). Each library
is also recorded under the system's content key (:func:`~.compiler.tick_key`), so that a later
compile finds it without building the symbolic tick (:func:`load_native`).

The loop is kept lean: the state in two buffers used in turn, the tick's body without checks
for absent arguments (small ticks), CasADi's fmin/fmax inlined, time-only outputs (sources)
computed ahead in a loop of their own, logs written into the run's array and checked against
the divergence bound as they are written. A large tick may compile in the background
(:class:`BackgroundBuild`) while its runs use the CasADi VM.
"""
from __future__ import annotations

import ctypes
import hashlib
import json
import math
import os
import platform
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import casadi as ca
import numpy as np

from .toolchain import cache_dir, cached_library, cached_record, compiler, store_library, store_record

__all__ = ["NativeTick", "build_native", "compiler", "load_native"]

_DRIVER = r"""
#include <math.h>
#include <stdlib.h>
#include <string.h>

/* Only the two entry points below leave the library (it is compiled with -fvisibility=hidden):
   the tick and CasADi's helpers stay internal, so gcc may inline them into the loop. */
#define COORDSIM_EXPORT __attribute__ ((visibility ("default")))

/* COORDSIM_NT > 0: the outputs that are functions of the tick alone (COORDSIM_NT values) come
   from source(k), computed for COORDSIM_AHEAD ticks at a time in a loop of its own, and the
   tick reads them as its fifth argument. */
#ifndef COORDSIM_NT
#define COORDSIM_NT 0
#endif
/* COORDSIM_NL: the number of logged values per tick (nL), known when the library is built */
#define COORDSIM_AHEAD 128

/* Run n ticks from state S (updated in place) with tunable parameters P. k0: first tick index;
   W: noise, column-major (nW x n); logs: with ld = 0 column-major (nL x n), else row j of
   signal j starts at logs + j * ld (a C-ordered array of ld ticks); states: (nS x n) or NULL.
   The state lives in two buffers used in turn (no copy per tick); with ``states`` each tick
   writes its next state straight into its column. bound > 0: *bad is set to the first tick
   (0-based) that logged a value that is not finite or beyond +-bound, -1 if none.
   Returns 0, or the 1-based tick at which the tick function failed (S then holds the state
   before it), or -1: out of memory. */
static int run_one(casadi_real* S, casadi_int nS, double k0, casadi_int n, const casadi_real* W,
                   casadi_int nW, const casadi_real* P, casadi_real* logs, casadi_int nL,
                   casadi_int ld, casadi_real* states, double bound, casadi_int* bad) {
  casadi_int sz_arg, sz_res, sz_iw, sz_w, i, j;
  const casadi_real** arg; casadi_real** res; casadi_int* iw; casadi_real* w; casadi_real* spare;
  casadi_real *cur, *next, *tmp, *row;
  casadi_real k, *lg;
  casadi_int first_bad = -1, step = ld ? ld : 1;
  int flag = 0;
#if COORDSIM_NT
  casadi_int s_arg, s_res, s_iw, s_w, ahead = 0, base = 0;
  const casadi_real** sarg; casadi_real** sres; casadi_int* siw; casadi_real* sw; casadi_real* T;
  casadi_real ks;
#endif
  tick_work(&sz_arg, &sz_res, &sz_iw, &sz_w);
  arg = (const casadi_real**) malloc(sizeof(casadi_real*) * (sz_arg > 5 ? sz_arg : 5));
  res = (casadi_real**) malloc(sizeof(casadi_real*) * (sz_res > 2 ? sz_res : 2));
  iw = (casadi_int*) malloc(sizeof(casadi_int) * (sz_iw > 0 ? sz_iw : 1));
  w = (casadi_real*) malloc(sizeof(casadi_real) * (sz_w > 0 ? sz_w : 1));
  spare = (casadi_real*) malloc(sizeof(casadi_real) * (nS > 0 ? nS : 1));
  row = (casadi_real*) malloc(sizeof(casadi_real) * (nL > 0 ? nL : 1));
  if (!arg || !res || !iw || !w || !spare || !row) flag = -1;
#if COORDSIM_NT
  source_work(&s_arg, &s_res, &s_iw, &s_w);
  sarg = (const casadi_real**) malloc(sizeof(casadi_real*) * (s_arg > 1 ? s_arg : 1));
  sres = (casadi_real**) malloc(sizeof(casadi_real*) * (s_res > 1 ? s_res : 1));
  siw = (casadi_int*) malloc(sizeof(casadi_int) * (s_iw > 0 ? s_iw : 1));
  sw = (casadi_real*) malloc(sizeof(casadi_real) * (s_w > 0 ? s_w : 1));
  T = (casadi_real*) malloc(sizeof(casadi_real) * COORDSIM_NT * COORDSIM_AHEAD);
  if (!sarg || !sres || !siw || !sw || !T) flag = -1;
#endif
  cur = S;
  next = spare;
  for (i = 0; i < n && !flag; ++i) {
#if COORDSIM_NT
    if (i == base + ahead) {  /* the next COORDSIM_AHEAD ticks' time-only outputs */
      base = i;
      ahead = n - i < COORDSIM_AHEAD ? n - i : COORDSIM_AHEAD;
      for (j = 0; j < ahead; ++j) {
        ks = (casadi_real) (k0 + (double) (i + j));
        sarg[0] = &ks; sres[0] = T + j * COORDSIM_NT;
        source(sarg, sres, siw, sw, 0);
      }
    }
    arg[4] = T + (i - base) * COORDSIM_NT;
#endif
    if (states) next = states + i * nS;
    k = (casadi_real) (k0 + (double) i);
    arg[0] = cur; arg[1] = &k; arg[2] = W + i * nW; arg[3] = P;
    lg = ld ? logs + i : logs + i * nL;
    res[0] = next; res[1] = ld ? row : lg;
    if (tick(arg, res, iw, w, 0)) { flag = (int) (i + 1); break; }
    if (ld) for (j = 0; j < COORDSIM_NL; ++j) logs[j * ld + i] = row[j];
    if (bound > 0 && first_bad < 0)
      for (j = 0; j < COORDSIM_NL; ++j)
        if (!(fabs(lg[j * step]) <= bound)) { first_bad = i; break; }
    if (states) { cur = next; }
    else { tmp = cur; cur = next; next = tmp; }
  }
  if (flag != -1 && cur != S) memcpy(S, cur, sizeof(casadi_real) * nS);
  if (bad) *bad = first_bad;
  free(arg); free(res); free(iw); free(w); free(spare); free(row);
#if COORDSIM_NT
  free(sarg); free(sres); free(siw); free(sw); free(T);
#endif
  return flag;
}

COORDSIM_EXPORT int coordsim_run(casadi_real* S, casadi_int nS, double k0, casadi_int n,
                 const casadi_real* W, casadi_int nW, const casadi_real* P, casadi_real* logs,
                 casadi_int nL, casadi_int ld, casadi_real* states, double bound, casadi_int* bad) {
  return run_one(S, nS, k0, n, W, nW, P, logs, nL, ld, states, bound, bad);
}

/* N independent runs of n ticks from t = 0, in parallel when compiled with OpenMP.
   S: (nS x N) initial states, final states on return; P: (nP x N); W: (nW x n x N);
   logs: (nL x n x N); flags: N results of run_one. */
COORDSIM_EXPORT void coordsim_batch(casadi_int N, casadi_real* S, casadi_int nS, casadi_int n,
                 const casadi_real* W, casadi_int nW, const casadi_real* P, casadi_int nP,
                 casadi_real* logs, casadi_int nL, int* flags) {
  long long r;
  #pragma omp parallel for schedule(dynamic)
  for (r = 0; r < (long long) N; ++r) {
    flags[r] = run_one(S + r * nS, nS, 0.0, n, nW ? W + r * nW * n : 0, nW, P + r * nP,
                       logs + r * nL * n, nL, 0, 0, 0.0, 0);
  }
}
"""

#: CasADi's helpers as it writes them (non-static: each use is a call to libm's fmin/fmax),
#: and the static inline versions the library gets instead. These give what glibc's fmin/fmax
#: give bit for bit (the first argument when it is not larger/smaller, so fmax(0, -0) = 0 and
#: fmax(-0, 0) = -0; a NaN loses to a number; checked on every pair of +-0, +-1, +-inf, NaN and
#: subnormals) and let gcc keep the tick in registers instead of calling libm.
_HELPERS = {
    "fmin": ("casadi_real casadi_fmin(casadi_real x, casadi_real y) {\n/* Pre-c99 compatibility */\n"
             "#if __STDC_VERSION__ < 199901L\n  return x<y ? x : y;\n#else\n  return fmin(x, y);\n#endif\n}\n",
             "static inline casadi_real casadi_fmin(casadi_real x, casadi_real y) { return (x <= y || y != y) ? x : y; }\n"),
    "fmax": ("casadi_real casadi_fmax(casadi_real x, casadi_real y) {\n/* Pre-c99 compatibility */\n"
             "#if __STDC_VERSION__ < 199901L\n  return x>y ? x : y;\n#else\n  return fmax(x, y);\n#endif\n}\n",
             "static inline casadi_real casadi_fmax(casadi_real x, casadi_real y) { return (x >= y || y != y) ? x : y; }\n"),
}


def inline_helpers(source: str) -> str:
    """The generated tick's source with CasADi's fmin/fmax helpers made static inline (see
    :data:`_HELPERS`); a helper written otherwise (another CasADi version) stays as it is."""
    for written, inline in _HELPERS.values():
        source = source.replace(written, inline)
    return source


_ENTRY = re.compile(r"CASADI_SYMBOL_EXPORT int (tick|source)\(const casadi_real\*\* arg, casadi_real\*\* res, "
                    r"casadi_int\* iw, casadi_real\* w, int mem\)\{\n  return (casadi_f\d+)\(arg, res, iw, w, mem\);")
_READ = re.compile(r"arg\[(\d+)\]\? arg\[\1\]\[(\d+)\] : 0")
_WRITE = re.compile(r"if \(res\[(\d+)\]!=0\) (res\[\1\]\[\d+\]=)")


def drop_null_checks(source: str) -> str:
    """The generated source with the checks for absent arguments and results (``arg[i]?
    arg[i][j] : 0``, ``if (res[i]!=0)``) removed from the bodies of the two functions the
    driver calls (``tick`` and ``source``): the driver always passes every argument and result
    (a zero-filled array for noise that the tick does not read), so each check is a branch per
    element and tick for nothing. Functions these call, which may get absent results, keep
    theirs."""
    for _, body in _ENTRY.findall(source):
        head = (f"static int {body}(const casadi_real** arg, casadi_real** res, casadi_int* iw, "
                f"casadi_real* w, int mem) {{\n")
        start = source.find(head)
        end = source.find("\n}\n", start)
        if start < 0 or end < 0:
            continue
        text = _WRITE.sub(r"\2", _READ.sub(r"arg[\1][\2]", source[start:end]))
        source = source[:start] + text + source[end:]
    return source


#: the null checks are dropped from ticks of at most this many instructions: on larger ones the
#: one branch-free block of code makes gcc's SSA updates much slower (ch7_two_robots_nnbc,
#: 67k instructions: 11 s -> 39 s of gcc at -O1) for a gain that only small ticks feel
LEAN_MAX_INSTRUCTIONS = 20_000


def _instructions(fn: ca.Function) -> int:
    try:
        return int(fn.n_instructions())
    except Exception:  # noqa: BLE001 - not an SX function: count it as large
        return LEAN_MAX_INSTRUCTIONS + 1


_CACHE: dict[str, "NativeTick"] = {}
_ONE = np.zeros(1)  # a valid pointer where C is told that an array has no elements
_ZEROS: dict[int, np.ndarray] = {}


def _zeros(n: int) -> np.ndarray:
    """A shared zero-filled array of at least n (and 1) elements, never written."""
    if n not in _ZEROS:
        _ZEROS[n] = np.zeros(max(1, n))
    return _ZEROS[n]


class NativeTick:
    """A compiled tick loop: ``run(S, k0, n, W) -> (S_final, logs, states)``."""

    def __init__(self, lib_path: Path, n_state: int, n_w: int, n_log: int, n_param: int = 0):
        self._lib = ctypes.CDLL(str(lib_path))
        self._path = lib_path
        fn = self._lib.coordsim_run
        dp = ctypes.POINTER(ctypes.c_double)
        ll = ctypes.c_longlong
        vp = ctypes.c_void_p  # arrays passed as their addresses (cheaper than data_as per call)
        fn.argtypes = [vp, ll, ctypes.c_double, ll, vp, ll, vp, vp, ll, ll, vp, ctypes.c_double,
                       ctypes.POINTER(ll)]
        fn.restype = ctypes.c_int
        self._fn = fn
        batch = self._lib.coordsim_batch
        batch.argtypes = [ll, dp, ll, ll, dp, ll, dp, ll, dp, ll, ctypes.POINTER(ctypes.c_int)]
        batch.restype = None
        self._batch = batch
        self.n_state, self.n_w, self.n_log, self.n_param = n_state, n_w, n_log, n_param
        self._pid = os.getpid()  # OpenMP is not fork-safe: a forked child must not enter the parallel loop
        self.note: str | None = None  # e.g. that a bad compile cache entry was rebuilt
        #: False when the tick never reads its noise input W (then W is not passed to C at all)
        self.uses_noise = True
        self.digest: str | None = None  # the cache entry's name (the hash of its source and flags)

    def run(self, S: np.ndarray, k0: int, n: int, W: np.ndarray, keep_states: bool = True,
            P: np.ndarray | None = None, out: np.ndarray | None = None):
        """Run ticks k0 ... k0 + n - 1 from state S (not changed): (final state, logs (n_log, n),
        the state after each tick (n_state, n) or None). ``out``: an (n_log, n) array the logs
        are written into (and returned) instead of a new one, with contiguous rows (e.g. columns
        of a C-ordered array) or contiguous columns."""
        return self.run_checked(S, k0, n, W, keep_states, P, out)[:3]

    def run_checked(self, S: np.ndarray, k0: int, n: int, W: np.ndarray, keep_states: bool = True,
                    P: np.ndarray | None = None, out: np.ndarray | None = None, bound: float = 0.0):
        """:meth:`run`, and with ``bound`` > 0 also the first tick (0-based, from k0) whose
        logged values are not all finite and within +-bound, or -1: checked in the C loop."""
        S = np.array(S, dtype=float, order="C")  # a copy: the C loop updates it in place
        use_w = self.n_w and self.uses_noise
        # noise the tick does not read: a zero-filled array all the same (every argument is passed)
        Wf = np.asfortranarray(W[:, :n], dtype=float) if use_w else _zeros(self.n_w)
        Pc = np.ascontiguousarray(P if P is not None else np.zeros(self.n_param), dtype=float)
        if Pc.size != self.n_param:
            raise ValueError(f"expected {self.n_param} tunable parameter values, got {Pc.size}")
        Pc = Pc if Pc.size else _ONE
        ld = 0  # the logs column by column (each tick's values side by side)
        if out is not None and out.shape == (self.n_log, n) and out.dtype == float and out.flags.writeable:
            if out.flags.f_contiguous:
                logs = out
            elif out.strides[1] == out.itemsize and out.strides[0] % out.itemsize == 0:
                logs, ld = out, max(1, out.strides[0] // out.itemsize)  # row by row, rows ld apart
            else:
                logs = np.empty((self.n_log, n), order="F")
        else:
            logs = np.empty((self.n_log, n), order="F")  # every column is written by its tick
        states = np.empty((self.n_state, n), order="F") if keep_states else None
        bad = ctypes.c_longlong(-1)
        flag = self._fn(S.ctypes.data, self.n_state, float(k0), n, Wf.ctypes.data,
                        self.n_w if use_w else 0,
                        Pc.ctypes.data, logs.ctypes.data if self.n_log else _ONE.ctypes.data,
                        self.n_log, ld, states.ctypes.data if keep_states else None,
                        float(bound) if bound > 0 and math.isfinite(bound) else 0.0, ctypes.byref(bad))
        if flag:
            raise RuntimeError(f"tick function failed at tick {k0 + flag - 1}")
        return S, logs, states, int(bad.value)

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


_OPENMP: dict[str, bool] = {}
_ARCH: dict[str, bool] = {}
#: x86-64 CPUs since about 2009 (SSE4.1/4.2, POPCNT): floor/ceil as one instruction (roundsd)
#: instead of a conversion sequence, the same results bit for bit (no FMA, no fast-math)
ARCH_FLAGS = ("-march=x86-64-v2",)


def _accepts(cc: str, name: str, flags: tuple[str, ...], memo: dict) -> bool:
    """Whether the compiler accepts ``flags`` on a tiny program. The answer is probed once per
    compiler (its path, size and modification time) and kept in the compile cache folder as
    ``<name>_<key>.txt``, so that a warm start does not pay the probe (about 0.1 s of gcc) in
    every new process."""
    try:
        st = os.stat(cc)
        key = hashlib.sha256(f"{cc}|{st.st_size}|{st.st_mtime_ns}".encode()).hexdigest()[:20]
    except OSError:
        key = None
    if key in memo:
        return memo[key]
    record = None
    if key is not None:
        try:
            record = cache_dir() / f"{name}_{key}.txt"
            answer = record.read_text().strip() if record.exists() else None
        except Exception:  # noqa: BLE001 - an unusable cache only costs the probe
            record, answer = None, None
        if answer in ("yes", "no"):
            memo[key] = answer == "yes"
            return memo[key]
    with tempfile.TemporaryDirectory() as d:
        src = Path(d) / "t.c"
        src.write_text("int main(void){return 0;}\n")
        ok = subprocess.run([cc, *flags, "-o", str(Path(d) / "t"), str(src)], capture_output=True).returncode == 0
    memo[key] = ok
    if record is not None:
        try:  # written whole under a temporary name, then renamed into place
            staged = record.with_name(f".{record.name}.{os.getpid()}.tmp")
            staged.write_text("yes\n" if ok else "no\n")
            os.replace(staged, record)
        except OSError:
            pass
    return ok


def _openmp_flags(cc: str) -> tuple[str, ...]:
    """``-fopenmp`` when the compiler accepts it (the batch driver then runs in parallel)."""
    return ("-fopenmp",) if _accepts(cc, "openmp", ("-fopenmp",), _OPENMP) else ()


#: the CPU features x86-64-v2 code may use, as /proc/cpuinfo names them
_V2_FEATURES = {"cx16", "lahf_lm", "popcnt", "pni", "sse4_1", "sse4_2", "ssse3"}


def _cpu_has_v2() -> bool:
    """Whether this CPU runs x86-64-v2 code (every feature in its /proc/cpuinfo flags)."""
    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                if line.startswith("flags"):
                    return _V2_FEATURES <= set(line.partition(":")[2].split())
    except OSError:
        pass
    return False


def _arch_flags(cc: str) -> tuple[str, ...]:
    """:data:`ARCH_FLAGS` on an x86-64 machine whose CPU has the features and whose compiler
    accepts them, else none."""
    if platform.machine().lower() not in ("x86_64", "amd64") or not _cpu_has_v2():
        return ()
    return ARCH_FLAGS if _accepts(cc, "arch", ARCH_FLAGS, _ARCH) else ()


def build_native(tick: ca.Function, flags: tuple[str, ...] = ("-O1",), split=None, key: str | None = None,
                 extra: dict | None = None, background: bool = False):
    """Generate, compile (or reuse) and load the native loop for ``tick(S, k, W, P) -> (S_next, log)``.

    ``split``: ``(tick_T, source)`` from :meth:`~.compiler.TickBuilder.symbolic_ticks`, the same
    tick with its time-only outputs computed ahead by ``source`` (what the library then runs).
    ``key``: the system's content key (:func:`~.compiler.tick_key`); the library's entry is then
    also recorded under it (with the JSON-serialisable ``extra``), so that :func:`load_native`
    finds it again without the tick.

    ``background``: when the library is not in the cache, gcc runs in a detached process that
    stores it there (also if this process ends first), and a :class:`BackgroundBuild` is
    returned at once (or None when this process already has such a build running)."""
    cc = compiler()
    if cc is None:
        raise RuntimeError("no C compiler (gcc/cc) found")
    tmp = Path(tempfile.mkdtemp(prefix="coordsim-native-"))
    try:
        cg = ca.CodeGenerator("tick_gen.c", {"with_header": False, "prefix": "coordsim_"})
        body, n_t = (tick, 0) if split is None else (split[0], split[1].size1_out(0))
        ins = body.sx_in() if body.is_a("SXFunction") else body.mx_in()
        cg.add(ca.Function("tick", ins, body.call(ins)))
        if n_t:
            cg.add(ca.Function("source", split[1].sx_in(), split[1].call(split[1].sx_in())))
        cg.generate(str(tmp) + os.sep)
        generated = inline_helpers((tmp / "tick_gen.c").read_text())
        if _instructions(body) <= LEAN_MAX_INSTRUCTIONS:
            generated = drop_null_checks(generated)
        source = f"#define COORDSIM_NT {n_t}\n#define COORDSIM_NL {tick.size1_out(1)}\n" + generated + _DRIVER
        flags = tuple(flags) + _openmp_flags(cc) + _arch_flags(cc) + ("-fvisibility=hidden",)
        digest = hashlib.sha256((source + " ".join(flags)).encode()).hexdigest()[:20]
        if digest in _CACHE:
            native = _CACHE[digest]
        else:
            lib = cache_dir() / f"tick_{digest}.so"
            usable, note = cached_library(lib)
            if not usable and background:
                return BackgroundBuild.start(cc, flags, source, lib, key, extra,
                                             (tick.size1_in(0), tick.size1_in(2), tick.size1_out(1), tick.size1_in(3)))
            if not usable:
                src = tmp / "tick_all.c"
                src.write_text(source)
                out = tmp / "tick.so"
                proc = subprocess.run([cc, *flags, "-shared", "-fPIC", "-o", str(out), str(src), "-lm"],
                                      capture_output=True, text=True)
                if proc.returncode != 0:
                    raise RuntimeError(f"C compilation failed:\n{proc.stderr[-2000:]}")
                store_library(out, lib)  # checksummed; concurrent processes never load a half-written file
            native = NativeTick(lib, tick.size1_in(0), tick.size1_in(2), tick.size1_out(1), tick.size1_in(3))
            native.note = note
            native.digest = digest
            _CACHE[digest] = native
        if key is not None:
            store_record(f"native_{key}", _record(digest, (native.n_state, native.n_w, native.n_log, native.n_param),
                                                  extra))
        return native
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


_RECORD_FORMAT = 1


def _record(digest: str, sizes, extra: dict | None) -> dict:
    return {"format": _RECORD_FORMAT, "digest": digest, "extra": extra or {}, "sizes": [int(v) for v in sizes]}


class BackgroundBuild:
    """gcc compiling a tick's library in a detached process (``python -m
    coordsim.engine.native``), which also stores it in the compile cache (checksummed) and
    records it under the system's key: a later compile loads it. At most one runs at a time
    per compile cache folder (a lock held by the detached process), and per process."""

    _running: "BackgroundBuild | None" = None

    def __init__(self, proc: subprocess.Popen, lib: Path, sizes: tuple, folder: Path):
        self.proc, self.lib, self.sizes, self.folder = proc, lib, sizes, folder

    @classmethod
    def start(cls, cc: str, flags: tuple, source: str, lib: Path, key: str | None, extra: dict | None,
              sizes: tuple) -> "BackgroundBuild | None":
        if cls._running is not None and cls._running.proc.poll() is None:
            return None
        lock = _build_lock()
        if lock is False:  # another process's background build is running (same cache folder)
            return None
        folder = Path(tempfile.mkdtemp(prefix="coordsim-native-bg-"))
        (folder / "tick_all.c").write_text(source)
        job = {"cc": cc, "flags": list(flags), "lib": str(lib), "key": key,
               "record": _record(lib.stem[len("tick_"):], sizes, extra)}
        (folder / "job.json").write_text(json.dumps(job))
        try:  # the child holds the lock (an inherited descriptor) until it ends
            proc = subprocess.Popen([sys.executable, "-m", __name__, str(folder)], stdin=subprocess.DEVNULL,
                                    stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True,
                                    pass_fds=() if lock is None else (lock,))
        finally:
            if lock is not None:
                os.close(lock)
        cls._running = cls(proc, lib, sizes, folder)
        return cls._running

    def done(self) -> bool:
        return self.proc.poll() is not None

    def wait(self) -> NativeTick:
        """Wait for the build and load the library (RuntimeError if gcc failed)."""
        self.proc.wait()
        digest = self.lib.stem[len("tick_"):]
        if digest in _CACHE:
            return _CACHE[digest]
        if not cached_library(self.lib)[0]:
            failed = self.folder / "failed.txt"
            why = failed.read_text()[-2000:] if failed.exists() else f"exit status {self.proc.returncode}"
            raise RuntimeError(f"C compilation failed:\n{why}")
        native = NativeTick(self.lib, *self.sizes)
        native.digest = digest
        _CACHE[digest] = native
        return native


def _build_lock():
    """An open descriptor holding the compile cache folder's background-build lock, False when
    another process holds it (one background build at a time per cache folder: the machine's
    cores are the runs' too), or None where there are no such locks."""
    try:
        import fcntl
    except ImportError:
        return None
    try:
        fd = os.open(cache_dir() / "background-build.lock", os.O_RDWR | os.O_CREAT, 0o600)
    except OSError:
        return None
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        os.close(fd)
        return False
    return fd


def _background_main(folder: str) -> int:
    """The detached build of :class:`BackgroundBuild`: gcc, then the library and its record
    into the cache; a failure is written to ``failed.txt`` in the job's folder."""
    folder = Path(folder)
    job = json.loads((folder / "job.json").read_text())
    out = folder / "tick.so"
    proc = subprocess.run([job["cc"], *job["flags"], "-shared", "-fPIC", "-o", str(out), str(folder / "tick_all.c"),
                           "-lm"], capture_output=True, text=True)
    if proc.returncode != 0:
        (folder / "failed.txt").write_text(proc.stderr)
        return 1
    store_library(out, Path(job["lib"]))
    if job.get("key"):
        store_record(f"native_{job['key']}", job["record"])
    shutil.rmtree(folder, ignore_errors=True)
    return 0


def load_native(key: str) -> tuple[NativeTick | None, dict, str | None]:
    """The library recorded under the content ``key`` by :func:`build_native`, loaded without
    building or generating anything: (native tick, the record's ``extra``, None); or (None, {},
    why not) when there is no usable record or library (the note is None when there simply is
    none, or the library's own entry is missing: building it again says why)."""
    record, note = cached_record(f"native_{key}")
    if record is None or record.get("format") != _RECORD_FORMAT:
        return None, {}, note
    digest = str(record.get("digest", ""))
    extra = record.get("extra") if isinstance(record.get("extra"), dict) else {}
    if digest in _CACHE:
        return _CACHE[digest], extra, None
    if not digest.isalnum():
        return None, {}, f"compile cache entry native_{key}.json names no library; rebuilt"
    lib = cache_dir() / f"tick_{digest}.so"
    if not cached_library(lib)[0]:  # gone or damaged: the full build finds it so and says why
        return None, {}, None
    n_state, n_w, n_log, n_param = (int(v) for v in record["sizes"])
    native = NativeTick(lib, n_state, n_w, n_log, n_param)
    native.digest = digest
    _CACHE[digest] = native
    return native, extra, None


if __name__ == "__main__":  # the detached build of a BackgroundBuild
    sys.exit(_background_main(sys.argv[1]))
