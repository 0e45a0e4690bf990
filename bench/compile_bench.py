"""Cold and warm compile time of every bundled diagram, each in a new Python process, split into
its phases.

    python bench/compile_bench.py [--timeout 600] [--pythonpath DIR] [--jit on|off] [--runs N]
                                  [--large-flags FLAGS] [DIAGRAM ...]

For each diagram (diagrams/*.yaml, diagrams/examples/*.yaml, or the ones given) two processes
run ``coordsim.compile(path)`` with the same new, empty cache folder (``COORDSIM_CACHE_DIR``):
"cold" (the first: nothing cached, gcc runs) and "warm" (the second: the block functions and
the C library come from the cache). Each process times the call as a whole and its phases, by
wrapping the public pieces it calls from the outside (no engine code is changed):

* ``load``    -- reading and checking the diagram (``engine.validate.load``);
* ``build``   -- ``engine.build.build_system`` (block equations built or read from the cache,
  feedthrough, sorting);
* ``lookup``  -- the compile cache looked up by the system's content (``engine.compiler.tick_key``:
  blocks, parameters, wiring, the package's source): on a hit the library is loaded (or the
  VM's serialised tick read) and nothing below runs;
* ``SX tick`` -- ``TickBuilder.symbolic_ticks``: the whole tick as one CasADi SX function;
* ``codegen`` -- ``engine.native.build_native`` minus the gcc runs and the library load:
  CasADi's C generation, hashing the source and the cache look-up by that hash (these three
  are one function call and cannot be separated from outside);
* ``gcc``     -- the compiler run on the generated source (0 on a cache hit), and ``probe`` the
  one-off check whether gcc accepts ``-fopenmp`` (a tiny program, once per process);
* ``dlopen``  -- loading the shared library (``NativeTick.__init__``, ctypes);
* ``C ready`` -- for a tick large enough that ``compile`` leaves gcc running in the background
  (``engine.simulate.BACKGROUND_MIN_INSTRUCTIONS``; the compiled system runs on the VM
  meanwhile): the time until the library was built and loaded (``wait_native``), else blank;
* ``other``   -- the rest of ``compile`` (layout, TickBuilder set-up, flags).

The import of the package (before the call) is printed apart, as is the wall time of the
whole process. Diagrams on the CasADi VM (cvodes/idas) or the interpreted path (python
blocks) have no codegen/gcc. The machine's load average is printed before and after: on a
shared machine wall times include the wait for a core.

Each diagram compiles on the path its ``simulation.jit`` asks for (several long runs of
closed chains say ``jit: off`` because gcc takes long on them, and run on the VM); ``--jit on``
forces C for every diagram to time gcc on those too. ``--runs N`` also times N runs of the compiled diagram after the cold compile (best of N, after
one warm-up run) and prints it, with a checksum of the logged signals (equal checksums: the
same results bit for bit); ``--large-flags "-O1"`` compiles the ticks that
``engine.simulate.native_flags`` does not give -O2 (over ``O2_MAX_INSTRUCTIONS``) with other
gcc flags, to compare compile and run time of two levels. ``--pythonpath DIR`` times another copy of the package (e.g. a commit unpacked with
``git archive`` into DIR/coordsim) to compare before and after a change.

Targets: cold compile <= 5 s and warm compile <= 0.5 s for every diagram.
"""
from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
COLD_TARGET_S = 5.0
WARM_TARGET_S = 0.5
PHASES = ("load", "build", "lookup", "sx", "codegen", "gcc", "probe", "dlopen", "other")


def bundled() -> list[Path]:
    """The bundled diagrams: diagrams/*.yaml, then diagrams/examples/*.yaml."""
    return sorted((ROOT / "diagrams").glob("*.yaml")) + sorted((ROOT / "diagrams" / "examples").glob("*.yaml"))


def child(path: str, jit: str | None = None, runs: int = 0, large_flags: str | None = None) -> dict:
    """Compile ``path`` once in this process with every phase timed; the figures as a dict."""
    t_imp = time.perf_counter()
    import coordsim
    facts: dict = {"package": str(Path(coordsim.__file__).parent)}
    from coordsim.engine import compiler as compiler_mod
    from coordsim.engine import native as native_mod
    from coordsim.engine import simulate as simulate_mod
    t_imp = time.perf_counter() - t_imp

    spent = dict.fromkeys(PHASES + ("build_native", "warm_start"), 0.0)

    def timed(key, fn):
        def wrapper(*a, **kw):
            t0 = time.perf_counter()
            try:
                return fn(*a, **kw)
            finally:
                spent[key] += time.perf_counter() - t0
        return wrapper

    simulate_mod.load_checked = timed("load", simulate_mod.load_checked)
    simulate_mod.build_system = timed("build", simulate_mod.build_system)
    sym = compiler_mod.TickBuilder.symbolic_ticks
    compiler_mod.TickBuilder.symbolic_ticks = lambda self, *a, **kw: timed("sx", sym)(self, *a, **kw)
    simulate_mod._warm_start = timed("warm_start", simulate_mod._warm_start)
    simulate_mod.build_native = timed("build_native", simulate_mod.build_native)
    init = native_mod.NativeTick.__init__
    native_mod.NativeTick.__init__ = lambda self, *a, **kw: timed("dlopen", init)(self, *a, **kw)
    flags_fn = simulate_mod.native_flags

    def native_flags(tick):
        out = flags_fn(tick)
        if large_flags and out != ("-O2",):
            out = tuple(large_flags.split())
        facts["flags"] = " ".join(out)
        try:
            facts["instructions"] = int(tick.n_instructions())
        except Exception:  # noqa: BLE001 - an MX tick has no instruction count
            pass
        return out

    simulate_mod.native_flags = native_flags
    run = native_mod.subprocess.run

    def gcc_run(cmd, *a, **kw):
        main = "-shared" in cmd
        if main:
            src = Path(cmd[-2])
            facts["source_bytes"] = src.stat().st_size if src.exists() else None
        t0 = time.perf_counter()
        try:
            return run(cmd, *a, **kw)
        finally:
            spent["gcc" if main else "probe"] += time.perf_counter() - t0

    native_mod.subprocess.run = gcc_run

    t0 = time.perf_counter()
    compiled = coordsim.compile(path, jit=jit)
    total = time.perf_counter() - t0
    if compiled.pending is not None:  # gcc still running in the background: compiled runs on the VM
        facts["background"] = True
        compiled.wait_native()
    facts["c_ready"] = time.perf_counter() - t0 if facts.get("background") else None
    if runs:
        import hashlib

        compiled.run()
        best = float("inf")
        for _ in range(runs):
            t1 = time.perf_counter()
            res = compiled.run()
            best = min(best, time.perf_counter() - t1)
        facts["run"] = best
        facts["checksum"] = hashlib.sha256(res.columns()[1].tobytes()).hexdigest()[:12]
    # the look-up by content: on a hit it loads the library (dlopen) or reads the VM's tick
    hit = spent["warm_start"] > 0 and spent["build_native"] == 0 and spent["sx"] == 0
    spent["lookup"] = max(0.0, spent["warm_start"] - (spent["dlopen"] if hit else 0.0))
    native_dlopen = 0.0 if hit else spent["dlopen"]
    spent["codegen"] = max(0.0, spent["build_native"] - spent["gcc"] - spent["probe"] - native_dlopen)
    spent["other"] = max(0.0, total - spent["load"] - spent["build"] - spent["warm_start"] - spent["sx"]
                         - spent["build_native"])
    return {"import": t_imp, "total": total, "path": compiled.path, **{p: spent[p] for p in PHASES}, **facts}


def run_child(diagram: Path, cache: str, timeout: float, pythonpath: str | None = None,
              jit: str | None = None, runs: int = 0, large_flags: str | None = None) -> dict:
    """One new process compiling ``diagram`` with cache folder ``cache``: its figures, and its wall time."""
    env = {**os.environ, "COORDSIM_CACHE_DIR": cache}
    if pythonpath:
        env["PYTHONPATH"] = pythonpath
    t0 = time.perf_counter()
    try:
        proc = subprocess.run([sys.executable, __file__, "--child", str(diagram), *(["--jit", jit] if jit else []),
                               "--runs", str(runs), *([f"--large-flags={large_flags}"] if large_flags else [])], cwd=ROOT, env=env,
                              capture_output=True, text=True, timeout=timeout)
    except subprocess.TimeoutExpired:
        return {"error": f"timed out after {timeout:g} s", "wall": time.perf_counter() - t0}
    wall = time.perf_counter() - t0
    lines = proc.stdout.strip().splitlines()
    if proc.returncode != 0 or not lines:
        err = (proc.stderr.strip().splitlines() or ["no output"])[-1]
        return {"error": f"exit {proc.returncode}: {err[:80]}", "wall": wall}
    return {**json.loads(lines[-1]), "wall": wall}


def _s(v) -> str:
    return "-" if v is None else f"{v:.2f}"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("diagrams", nargs="*", type=Path, help="default: every bundled diagram")
    ap.add_argument("--timeout", type=float, default=600.0, help="s per process")
    ap.add_argument("--pythonpath", default=None, help="PYTHONPATH of the processes (to time another copy)")
    ap.add_argument("--jit", choices=("on", "off"), default=None, help="default: each diagram's simulation.jit")
    ap.add_argument("--runs", type=int, default=0, help="time N runs after the cold compile (best of N)")
    ap.add_argument("--large-flags", default=None, help="gcc flags for the ticks not given -O2 (e.g. '-O1')")
    ap.add_argument("--child", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.child:
        print(json.dumps(child(args.child, args.jit, args.runs, args.large_flags)))
        return 0
    from _common import print_table  # only the parent: _common sets a cache folder of its own

    diagrams = [d.resolve() for d in args.diagrams] or bundled()
    load0 = os.getloadavg()
    t_all = time.perf_counter()
    rows, sums, failed, over = [], dict.fromkeys(("cold", "warm") + PHASES, 0.0), 0, [0, 0]
    warm_phases = dict.fromkeys(PHASES, 0.0)
    packages = set()
    runs = []
    for d in diagrams:
        folder = tempfile.mkdtemp(prefix="coordsim-compile-bench-")
        try:
            cold = run_child(d, folder, args.timeout, args.pythonpath, args.jit, args.runs, args.large_flags)
            warm = run_child(d, folder, args.timeout, args.pythonpath, args.jit, 0, args.large_flags) if "error" not in cold else {"error": "cold failed"}
        finally:
            shutil.rmtree(folder, ignore_errors=True)
        name = str(d.relative_to(ROOT)) if d.is_relative_to(ROOT) else str(d)
        if "error" in cold or "error" in warm:
            failed += 1
            rows.append([name, "", "", "", *[""] * len(PHASES), "", "", "", "", "", "", cold.get("error") or warm.get("error")])
            print(f"  {name}: {cold.get('error') or warm.get('error')}", file=sys.stderr, flush=True)
            continue
        packages.add(cold.get("package"))
        over[0] += cold["total"] > COLD_TARGET_S
        over[1] += warm["total"] > WARM_TARGET_S
        sums["cold"] += cold["total"]
        sums["warm"] += warm["total"]
        for p in PHASES:
            sums[p] += cold[p]
            warm_phases[p] += warm[p]
        size = cold.get("source_bytes")
        rows.append([name, cold["path"], _s(cold["total"]), _s(cold.get("c_ready")), *[_s(cold[p]) for p in PHASES],
                     _s(warm["total"]), f"{warm['sx']:.2f}/{warm['codegen']:.2f}", _s(cold["import"]),
                     _s(cold["wall"]), f"{size / 1e3:.0f}" if size else "-",
                     f"{cold.get('instructions', '-')} {cold.get('flags', '')}".strip(), ""])
        if "run" in cold:
            runs.append([name, cold.get("flags", "-"), _s(cold["gcc"]), f"{cold['run']:.3f}", cold["checksum"]])
        print(f"  {name}: cold {cold['total']:.2f} s (sx {cold['sx']:.2f}, codegen {cold['codegen']:.2f}, "
              f"gcc {cold['gcc']:.2f}), warm {warm['total']:.2f} s", file=sys.stderr, flush=True)
    load1 = os.getloadavg()
    print("coordsim.compile(path), cold (new empty cache) and warm (same cache), each in a new process; "
          "times in s" + (f"; jit forced {args.jit}" if args.jit else "")
          + (f"; large ticks with {args.large_flags}" if args.large_flags else "") + (f"; PYTHONPATH={args.pythonpath}" if args.pythonpath else ""))
    print(f"machine: {os.cpu_count()} cores, load average (1/5/15 min) {'/'.join(f'{v:.1f}' for v in load0)} at "
          f"the start, {'/'.join(f'{v:.1f}' for v in load1)} at the end")
    print(f"package timed: {', '.join(sorted(p for p in packages if p))}")
    heads = ["diagram", "path", "cold", "C ready", "load", "build", "lookup", "SX tick", "codegen", "gcc", "probe", "dlopen", "other",
             "warm", "warm SX/codegen", "import", "process", "C kB", "instr flags", "error"]
    print_table(heads, rows + [["total", "", _s(sums["cold"]), "", *[_s(sums[p]) for p in PHASES], _s(sums["warm"]),
                                f"{warm_phases['sx']:.2f}/{warm_phases['codegen']:.2f}", "", "", "", "", "", ""]],
                "ll" + "r" * 17 + "l")
    if runs:
        print(f"run time after the cold compile, best of {args.runs} (checksum: SHA-256 of the logged signals)")
        print_table(["diagram", "flags", "gcc s", "run s", "checksum"], runs, "llrrl")
    if sums["cold"]:
        share = ", ".join(f"{p} {100 * sums[p] / sums['cold']:.0f} %" for p in PHASES)
        wshare = ", ".join(f"{p} {100 * warm_phases[p] / sums['warm']:.0f} %" for p in PHASES if sums["warm"])
        print(f"cold total {sums['cold']:.1f} s: {share}")
        print(f"warm total {sums['warm']:.1f} s: {wshare}")
    print(f"{len(rows)} diagrams in {time.perf_counter() - t_all:.1f} s; over the targets (cold <= "
          f"{COLD_TARGET_S:g} s, warm <= {WARM_TARGET_S:g} s): {over[0]} cold, {over[1]} warm; {failed} failed")
    met = bool(rows) and not failed and over == [0, 0]  # no diagram found is no measurement
    print("target met" if met else "TARGET MISSED")
    return 0 if met else 1


if __name__ == "__main__":
    sys.exit(main())
