"""An imported co-simulation FMU inside the compiled tick: the ``fmu`` block's outputs and
update as calls of the FMU's own FMI functions from C, so a diagram with an FMU keeps the
native (or CasADi VM) path instead of dropping to the interpreted one.

For each eligible ``fmu`` block (co-simulation, a C compiler present; ports of any numeric or
Boolean type) a small C library is generated and compiled (cached by its source's hash). It
holds the FMU instance's pointer and the addresses of its setters and getters (one per
variable type of its inputs and outputs: ``fmi2SetReal``, ``fmi2GetInteger``, ``fmi3SetInt32``,
``fmi3GetBoolean``, ...; values converted from and to the engine's doubles, integers rounded,
Booleans nonzero) and of ``doStep``, bound by :meth:`NativeFmu.bind` after fmpy has loaded and
instantiated the FMU, and exports two CasADi external functions that the block's symbolic
equations call:

* ``<id>_out(t, u, known) -> y``: at a sample hit (t equal to the next sample time of the
  block) sets the inputs whose ``known`` entry (one per value reference) is 1 (one setter
  call per type), leaves initialisation mode the first time all are known (so the FMU
  initialises with the inputs of t0), and reads all outputs (one getter call per type); otherwise
  returns the values read last. The engine calls it with only some inputs known where it
  needs an output without dependencies before the others (a loop through the FMU);
* ``<id>_upd(t, u, y) -> t_next``: at a sample hit sets all inputs and calls ``doStep``
  ``n_sub`` times with step h (``y`` is an argument only so that the tick reads the outputs
  before it steps); returns the next sample time, kept as the block's one state.

A failed FMI call or a termination request does not make the tick fail (the samples already
computed are kept): the library records it (time, function, status; for a termination the
FMU's last successful time), stops calling the FMU (its outputs hold), and the engine asks
:meth:`NativeFmu.outcome` after every chunk of ticks. The inputs of an instant are the ones
given with the last call at that instant. Runs are sequential: one instance of the library
state per block (a batched or parallel run of the same diagram would share it).
"""
from __future__ import annotations

import ctypes
import hashlib
import subprocess
from pathlib import Path

from . import archive
from .errors import FmuError
from .importer import fmu_cache_dir

_C = r"""
#include <math.h>
#include <stdio.h>
#include <string.h>
#include <stdbool.h>
#include <stdint.h>
typedef long long int casadi_int;
typedef double casadi_real;
#define NIN %(nin)d   /* values */
#define NOUT %(nout)d
#define RIN %(rin)d   /* value references (FMI 3 array variables hold several values) */
#define A(n) ((n) > 0 ? (n) : 1)
typedef int (*step2_t)(void*, double, double, int);
typedef int (*step3_t)(void*, double, double, bool, bool*, bool*, bool*, double*);
typedef int (*exit_t)(void*);
typedef int (*bstatus_t)(void*, int, int*);
typedef int (*rstatus_t)(void*, int, double*);

#define NG %(ng)d   /* input and output groups: one FMI getter/setter each (one per variable type) */
static struct {
  int bound, major, in_init, state; /* state: 0 running, 1 terminated, 2 failed */
  void *c, *step, *exit_init, *bstatus, *rstatus, *gf[A(NG)];
  double ts, h, t_next, t_at, t_end; int n_sub, status;
  double y[A(NOUT)];
  char what[64];
} S;

static int hit(double t) { return S.state == 0 && fabs(t - S.t_next) <= 1e-9 * S.ts; }

static void failed(double t, const char *what, int status) {
  S.state = 2; S.t_at = t; S.status = status; snprintf(S.what, sizeof S.what, "%%s", what);
}

%(groups)s
static int set_inputs(double t, const double *u);
static int in_init_exit(double t) {
  int st;
  if (!S.in_init) return 0;
  st = ((exit_t) S.exit_init)(S.c);
  S.in_init = 0;
  if (st > 1) { failed(t, S.major == 3 ? "fmi3ExitInitializationMode" : "fmi2ExitInitializationMode", st); return 1; }
  return 0;
}
/* the inputs whose mask entry (one per value reference) is set; *all: every one is */
static int set_known(double t, const double *u, const double *mask, int *all) {
  int i;
  *all = 1;
  for (i = 0; i < RIN; ++i) if (!mask || mask[i] < 0.5) *all = 0;
  return set_groups(t, u, mask, *all);
}
static int set_inputs(double t, const double *u) { return set_groups(t, u, 0, 1); }

CASADI_EXPORT void %(id)s_bind(void *c, void **fns, int major, double ts, double h, int n_sub, double t0) {
  int g;
  S.c = c; S.step = fns[0]; S.exit_init = fns[1]; S.bstatus = fns[2]; S.rstatus = fns[3]; S.major = major;
  for (g = 0; g < NG; ++g) S.gf[g] = fns[4 + g];
  S.ts = ts; S.h = h; S.n_sub = n_sub; S.t_next = t0; S.in_init = 1; S.state = 0;
  S.t_at = S.t_end = t0; S.status = 0; S.what[0] = 0; S.bound = 1;
  memset(S.y, 0, sizeof S.y);
}
CASADI_EXPORT void %(id)s_unbind(void) { S.bound = 0; }
/* 0 running; 1 terminated at t_end in the step from t_at; 2 failed at t_at in `what` with status */
CASADI_EXPORT int %(id)s_outcome(double *t_at, double *t_end, int *status, char *what, int n) {
  *t_at = S.t_at; *t_end = S.t_end; *status = S.status; snprintf(what, n, "%%s", S.what);
  return S.state;
}
CASADI_EXPORT int %(id)s_in_init(void) { return S.in_init; }

CASADI_EXPORT int %(id)s_out(const casadi_real **arg, casadi_real **res, casadi_int *iw, casadi_real *w, int mem) {
  double t;
  (void) iw; (void) w; (void) mem;
  if (!S.bound) return 1;
  t = arg[0] ? arg[0][0] : 0.0;
  if (hit(t)) {
    int all;
    if (!set_known(t, arg[1], arg[2], &all) && !(all && in_init_exit(t))) get_groups(t);
  }
  if (res[0] && NOUT) memcpy(res[0], S.y, sizeof(double) * NOUT);
  return 0;
}

CASADI_EXPORT int %(id)s_upd(const casadi_real **arg, casadi_real **res, casadi_int *iw, casadi_real *w, int mem) {
  double t, tt;
  int i, st;
  (void) iw; (void) w; (void) mem;
  if (!S.bound) return 1;
  t = arg[0] ? arg[0][0] : 0.0;
  if (hit(t) && !set_inputs(t, arg[1]) && !in_init_exit(t)) {
    tt = t;
    for (i = 0; i < S.n_sub && S.state == 0; ++i) {
      if (S.major == 3) {
        bool event = 0, term = 0, early = 0; double last = tt + S.h;
        st = ((step3_t) S.step)(S.c, tt, S.h, 1, &event, &term, &early, &last);
        if (st > 1) failed(t, "fmi3DoStep", st);
        else if (term) { S.state = 1; S.t_at = t; S.t_end = last; }
      } else {
        st = ((step2_t) S.step)(S.c, tt, S.h, 1);
        if (st == 2) {  /* fmi2Discard: terminated? */
          int terminated = 0; double last = tt;
          if (((bstatus_t) S.bstatus)(S.c, 3, &terminated) <= 1 && terminated) {
            if (((rstatus_t) S.rstatus)(S.c, 2, &last) > 1) last = tt;
            S.state = 1; S.t_at = t; S.t_end = last;
          } else failed(t, "fmi2DoStep", st);
        } else if (st > 1) failed(t, "fmi2DoStep", st);
      }
      tt += S.h;
    }
    if (S.state == 0) S.t_next = tt;
  }
  if (res[0]) res[0][0] = S.t_next;
  return 0;
}

%(api)s
"""

_API = r"""
static const casadi_int %(id)s_sp_1[3] = {1, 1, 1};
static const casadi_int %(id)s_sp_in[3] = {NIN, 1, 1};
static const casadi_int %(id)s_sp_out[3] = {NOUT, 1, 1};
CASADI_EXPORT casadi_int %(id)s_out_n_in(void) { return 3; }
CASADI_EXPORT casadi_int %(id)s_out_n_out(void) { return 1; }
static const casadi_int %(id)s_sp_mask[3] = {RIN, 1, 1};
CASADI_EXPORT const casadi_int *%(id)s_out_sparsity_in(casadi_int i) {
  return i == 0 ? %(id)s_sp_1 : i == 1 ? %(id)s_sp_in : %(id)s_sp_mask; }
CASADI_EXPORT const casadi_int *%(id)s_out_sparsity_out(casadi_int i) { (void) i; return %(id)s_sp_out; }
CASADI_EXPORT casadi_int %(id)s_upd_n_in(void) { return 3; }
CASADI_EXPORT casadi_int %(id)s_upd_n_out(void) { return 1; }
CASADI_EXPORT const casadi_int *%(id)s_upd_sparsity_in(casadi_int i) {
  return i == 0 ? %(id)s_sp_1 : i == 1 ? %(id)s_sp_in : %(id)s_sp_out; }
CASADI_EXPORT const casadi_int *%(id)s_upd_sparsity_out(casadi_int i) { (void) i; return %(id)s_sp_1; }
"""

_LOADED: dict[str, ctypes.CDLL] = {}


def _compiler() -> str | None:
    from ..engine.toolchain import compiler

    return compiler()


# FMI type (as fmpy names its accessors) -> C type, conversion from a double x
_CTYPES = {2: {"Real": ("double", "x"), "Integer": ("int", "(int) llround(x)"), "Boolean": ("int", "(x) != 0.0")},
           3: {"Float64": ("double", "x"), "Float32": ("float", "(float) x"), "Int8": ("int8_t", "(int8_t) llround(x)"),
               "UInt8": ("uint8_t", "(uint8_t) llround(x)"), "Int16": ("int16_t", "(int16_t) llround(x)"),
               "UInt16": ("uint16_t", "(uint16_t) llround(x)"), "Int32": ("int32_t", "(int32_t) llround(x)"),
               "UInt32": ("uint32_t", "(uint32_t) llround(x)"), "Int64": ("int64_t", "(int64_t) llround(x)"),
               "UInt64": ("uint64_t", "(uint64_t) llround(x)"), "Boolean": ("bool", "(x) != 0.0")}}


def _kind(fmi_type: str, major: int) -> str:
    from .importer import value_kind

    return value_kind(fmi_type, major)


def eligible(info) -> str | None:
    """Why the FMU cannot run inside the compiled tick (None: it can)."""
    if info.interface != "co-simulation":
        return "model exchange is integrated by the block itself"
    kinds = {_kind(t, info.major) for s in info.inputs + info.outputs for t, _, _ in s.segments}
    other = kinds - set(_CTYPES[info.major])
    if other:
        return f"ports of type {', '.join(sorted(other))}"
    if _compiler() is None:
        return "no C compiler"
    return None


def _groups(info) -> tuple[list, list]:
    """Inputs and outputs grouped by FMI type, in port order: (kind, [(vr, segment index,
    [flat positions of its values])])."""
    out = []
    for sigs in (info.inputs, info.outputs):
        groups: dict[str, list] = {}
        pos = seg = 0
        for sig in sigs:
            for t, vr, n in sig.segments:
                groups.setdefault(_kind(t, info.major), []).append((vr, seg, list(range(pos, pos + n))))
                pos += n
                seg += 1
        out.append(list(groups.items()))
    return out[0], out[1]


def _group_code(info, ins, outs) -> str:
    """C of one setter per input group and one getter per output group (FMI function
    pointers S.gf[g], inputs first), and set_groups / get_groups calling them all."""
    three = info.major == 3
    code, sets, gets = [], [], []
    for g, (kind, items) in enumerate(ins + outs):
        ctype, conv = _CTYPES[info.major][kind]
        nvr, nval = len(items), sum(len(p) for _, _, p in items)
        vrs = ", ".join(str(vr) for vr, _, _ in items)
        segs = ", ".join(str(sg) for _, sg, _ in items)
        cnts = ", ".join(str(len(p)) for _, _, p in items)
        poss = ", ".join(str(i) for _, _, p in items for i in p)
        fname = ("fmi3" if three else "fmi2") + ("Set" if g < len(ins) else "Get") + kind
        extra = ", size_t" if three else ""
        code.append(f"static const unsigned VR{g}[{nvr}] = {{{vrs}}};\n"
                    f"static const int SEG{g}[{nvr}] = {{{segs}}}, CNT{g}[{nvr}] = {{{cnts}}}, POS{g}[{nval}] = {{{poss}}};")
        if g < len(ins):
            call = f"((int (*)(void*, const unsigned*, size_t, const {ctype}*{extra})) S.gf[{g}])(S.c, vr, nr, v" + (
                ", nv)" if three else ")")
            code.append(f"""static int set{g}(double t, const double *u, const double *mask, int all) {{
  unsigned vr[{nvr}]; {ctype} v[{nval}]; int i, j, nr = 0, nv = 0, p = 0, st; double x;
  for (i = 0; i < {nvr}; ++i) {{
    if (all || (mask && mask[SEG{g}[i]] > 0.5)) {{
      vr[nr++] = VR{g}[i];
      for (j = 0; j < CNT{g}[i]; ++j) {{ x = u ? u[POS{g}[p + j]] : 0.0; v[nv++] = {conv}; }}
    }}
    p += CNT{g}[i];
  }}
  if (!nr) return 0;
  st = {call};
  if (st > 1) {{ failed(t, "{fname}", st); return 1; }}
  return 0;
}}""")
            sets.append(f"set{g}(t, u, mask, all)")
        else:
            call = f"((int (*)(void*, const unsigned*, size_t, {ctype}*{extra})) S.gf[{g}])(S.c, VR{g}, {nvr}, v" + (
                f", {nval})" if three else ")")
            code.append(f"""static int get{g}(double t) {{
  {ctype} v[{nval}]; int i, st = {call};
  if (st > 1) {{ failed(t, "{fname}", st); return 1; }}
  for (i = 0; i < {nval}; ++i) S.y[POS{g}[i]] = (double) v[i];
  return 0;
}}""")
            gets.append(f"get{g}(t)")
    code.append("static int set_groups(double t, const double *u, const double *mask, int all) {\n"
                "  (void) t; (void) u; (void) mask; (void) all;\n"
                f"  return {' || '.join(sets) or '0'};\n}}")
    code.append("static int get_groups(double t) {\n  (void) t;\n"
                f"  return {' || '.join(gets) or '0'};\n}}")
    return "\n".join(code)


def _accessor_names(info, ins, outs) -> list[str]:
    pre = "fmi3" if info.major == 3 else "fmi2"
    return [f"{pre}Set{k}" for k, _ in ins] + [f"{pre}Get{k}" for k, _ in outs]


class NativeFmu:
    """The compiled bridge of one ``fmu`` block (see the module docstring)."""

    def __init__(self, block_name: str, info, ts: float, h: float, n_sub: int):
        import casadi as ca

        self.info = info
        self.vin = [vr for s in info.inputs for _, vr, _ in s.segments]
        self.vout = [vr for s in info.outputs for _, vr, _ in s.segments]
        self.in_groups, self.out_groups = _groups(info)
        self.ts, self.h, self.n_sub = float(ts), float(h), int(n_sub)
        key = f"{block_name}|{info.file}|{info.guid}|{self.in_groups}|{self.out_groups}"
        self.id = "cfmu_" + hashlib.sha256(key.encode()).hexdigest()[:16]
        count = lambda sigs: sum(s.size for s in sigs)  # noqa: E731
        sizes = dict(nin=count(info.inputs), nout=count(info.outputs), rin=len(self.vin), id=self.id,
                     ng=len(self.in_groups) + len(self.out_groups))
        source = "#define CASADI_EXPORT __attribute__((visibility(\"default\")))\n" + _C % dict(
            sizes, api=_API % sizes, groups=_group_code(info, self.in_groups, self.out_groups))
        self.lib_path = self._build(source)
        if self.id not in _LOADED:  # global: the compiled tick resolves the functions by name
            _LOADED[self.id] = ctypes.CDLL(str(self.lib_path), mode=ctypes.RTLD_GLOBAL)
        self.lib = _LOADED[self.id]
        self.f_out = ca.external(f"{self.id}_out", str(self.lib_path))
        self.f_upd = ca.external(f"{self.id}_upd", str(self.lib_path))
        self.runner = None

    def _build(self, source: str) -> Path:
        cc = _compiler()
        flags = ["-O2", "-shared", "-fPIC"]
        digest = hashlib.sha256((source + cc + " ".join(flags)).encode()).hexdigest()[:20]
        from ..engine.toolchain import cached_library, store_library

        cache = fmu_cache_dir()
        lib = cache / f"{self.id}_{digest}.so"
        if cached_library(lib)[0]:  # only an entry whose checksum still matches: never a swapped library
            return lib
        work = archive.private_tempdir("coordsim-fmu-native-")
        try:
            (work / "bridge.c").write_text(source)
            out = work / "bridge.so"
            proc = subprocess.run([cc, *flags, str(work / "bridge.c"), "-o", str(out), "-lm"],
                                  capture_output=True, text=True)
            if proc.returncode != 0:
                raise FmuError(f"{self.info.file}: compiling the FMU's native bridge failed: "
                               f"{proc.stderr.strip()[-1500:]}", file=self.info.file)
            store_library(out, lib)
            return lib
        finally:
            archive.remove_tree(work)

    def bind(self, runner, t0: float) -> None:
        """Point the bridge at ``runner``'s instance (started, in initialisation mode)."""
        s = runner.slave
        three = self.info.major == 3
        names = ((["fmi3DoStep", "fmi3ExitInitializationMode", None, None] if three else
                  ["fmi2DoStep", "fmi2ExitInitializationMode", "fmi2GetBooleanStatus", "fmi2GetRealStatus"])
                 + _accessor_names(self.info, self.in_groups, self.out_groups))
        fns = (ctypes.c_void_p * len(names))(*[ctypes.cast(getattr(s.dll, n), ctypes.c_void_p).value if n else None
                                               for n in names])
        self._keep = fns
        bind = getattr(self.lib, f"{self.id}_bind")
        bind.argtypes = [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_int, ctypes.c_double, ctypes.c_double,
                         ctypes.c_int, ctypes.c_double]
        bind(s.component, fns, 3 if three else 2, self.ts, self.h, self.n_sub, float(t0))
        self.runner = runner

    def unbind(self) -> None:
        getattr(self.lib, f"{self.id}_unbind")()
        self.runner = None

    def in_initialization(self) -> bool:
        return bool(getattr(self.lib, f"{self.id}_in_init")())

    def outcome(self):
        """None while running; ("terminated", t_step, t_end, reason) or ("failed", t, message)."""
        t_at, t_end, status = ctypes.c_double(), ctypes.c_double(), ctypes.c_int()
        what = ctypes.create_string_buffer(64)
        fn = getattr(self.lib, f"{self.id}_outcome")
        fn.argtypes = [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_void_p, ctypes.c_char_p, ctypes.c_int]
        state = fn(ctypes.byref(t_at), ctypes.byref(t_end), ctypes.byref(status), what, 64)
        if state == 0:
            return None
        log = ("; FMU log: " + " | ".join(self.runner.log)) if self.runner is not None and self.runner.log else ""
        if state == 1:
            how = ("fmi3DoStep returned terminateSimulation = true" if self.info.major == 3
                   else "fmi2DoStep returned fmi2Discard and fmi2Terminated is true")
            return "terminated", t_at.value, t_end.value, how + log
        from .errors import status_name

        name = what.value.decode()
        return "failed", t_at.value, (f"{self.info.file}: {name} returned "
                                      f"{status_name(status.value, self.info.fmi_version)}" + log)
