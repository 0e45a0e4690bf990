"""FMU benchmark: an exported coordinator run through fmpy versus the same block in the engine.

    python bench/fmu_bench.py [--steps 20000] [--repeat 3] [--nnbc]

Measured in one run, each as steps per second (best of ``--repeat``):

1. the block in the engine's native path (a diagram of the block fed by sine sources, the
   whole horizon in one compiled C loop; compile time excluded);
2. the block exported as an FMI 2.0 co-simulation FMU and stepped from Python with fmpy's
   ``FMU2Slave``: per step one ``setReal`` of all inputs, one ``getReal`` of all outputs and one
   ``doStep``;
3. the same loop on a trivial exported FMU (one gain, no state): fmpy's own per-step floor;
4. the exported FMU imported back as an ``fmu`` block: its ``outputs`` and ``update`` called
   directly per sample from Python (the block's own cost over fmpy's); inside the same
   diagram, where the compiled tick calls the FMU's FMI functions itself (the native path,
   :mod:`coordsim.fmus.native_fmu`), with the largest difference of its results from the
   native block's diagram; and the same diagram with ``native: false`` (the interpreted
   path, which evaluates every block per tick from Python). Targets of the issue: the
   diagram with the imported FMU at <= fmpy's own cost per step and >= 10x faster than the
   interpreted path.

The default block is the NN controller of diagrams/ch7_thermal_nn.yaml; ``--nnbc`` adds the
NNBC of diagrams/ch7_two_robots_nnbc.yaml (its export compiles ~20 s of C).

Export rows: whole diagrams exported and run by fmpy's own ``simulate_fmu`` against
``coordsim run`` of the same diagram (samples per second of each, compile excluded, and the
largest difference): the ch7 thermal PI loop and the ch3 computed-torque arm as co-simulation
FMUs (the engine's tick inside; expected difference 0), and the arm as a model-exchange FMU
(fmpy's CVODE at rtol 1e-10; expected difference: the integrators' accuracy, ~1e-8).
"""
from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
os.environ.setdefault("COORDSIM_CACHE_DIR", tempfile.mkdtemp(prefix="coordsim-fmu-bench-"))

from coordsim.engine.block import REGISTRY  # noqa: E402
from coordsim.engine.build import build_system  # noqa: E402
from coordsim.engine.diagram.reader import BlockSpec, Connection, SignalRef, SimSpec, load_diagram  # noqa: E402
from coordsim.engine.errors import SourceLocation  # noqa: E402
from coordsim.engine.simulate import compile_system  # noqa: E402
from coordsim.fmus.export import export_diagram, export_fmu  # noqa: E402


def block_diagram(path: Path, name: str, steps: int, replacement: dict | None = None):
    """The diagram of ``path`` reduced to block ``name`` (or its replacement) fed by sines."""
    d = load_diagram(path)
    spec = d.block(name)
    block = build_system(d).blocks[name]
    loc = SourceLocation(str(path))
    if replacement is not None:
        spec = replace(spec, type=replacement["type"], params={k: v for k, v in replacement.items() if k != "type"})
    specs, conns = [spec], []
    for i, p in enumerate(block.input_ports()):
        src = f"src_{p.name}"
        amp = [0.5 + 0.1 * j for j in range(p.size)]
        specs.append(BlockSpec(src, "sine", {"amplitude": amp, "frequency": 1.0 / (37.0 * (i + 1) * block.sample_time),
                                             "unit": p.unit}, None, loc))
        conns.append(Connection(SignalRef(src, "y"), SignalRef(name, p.name), loc))
    log = tuple(SignalRef(name, p.name) for p in block.output_ports())
    sim = SimSpec(duration=(steps - 1) * block.sample_time, jit="on")
    return replace(d, blocks=tuple(specs), connections=tuple(conns), log=log, metrics=(), sim=sim,
                   exposed_inputs={}, exposed_outputs={}, extras={}), block


def engine_rate(diagram, repeat: int) -> tuple[float, str]:
    compiled = compile_system(build_system(diagram))
    best = min(_timed(compiled.run) for _ in range(repeat))
    return compiled.n_ticks / best, compiled.path


def _timed(fn) -> float:
    t0 = time.perf_counter()
    res = fn()
    wall = time.perf_counter() - t0
    return float(res.info.get("run_time_s", wall)) if hasattr(res, "info") else wall


def fmpy_rate(fmu: Path, steps: int, repeat: int, seed: int = 0) -> float:
    """steps/s of set inputs / get outputs / doStep through fmpy's FMU2Slave."""
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave

    md = read_model_description(str(fmu))
    ins = [v.valueReference for v in md.modelVariables if v.causality == "input"]
    outs = [v.valueReference for v in md.modelVariables if v.causality == "output"]
    ts = float(md.defaultExperiment.stepSize)
    unzip = extract(str(fmu))
    u = np.random.default_rng(seed).uniform(-1, 1, (steps, len(ins))).tolist()
    best = float("inf")
    for _ in range(repeat):
        s = FMU2Slave(guid=md.guid, unzipDirectory=unzip, modelIdentifier=md.coSimulation.modelIdentifier,
                      instanceName="bench")
        s.instantiate()
        s.setupExperiment(startTime=0.0)
        s.enterInitializationMode()
        s.exitInitializationMode()
        t = 0.0
        t0 = time.perf_counter()
        for k in range(steps):
            s.setReal(ins, u[k])
            s.getReal(outs)
            s.doStep(t, ts)
            t += ts
        best = min(best, time.perf_counter() - t0)
        s.terminate()
        s.freeInstance()
    return steps / best


def block_rate(fmu: Path, steps: int, repeat: int, seed: int = 0) -> float:
    """steps/s of the ``fmu`` block's outputs + update per sample, called directly."""
    from coordsim.engine.block import Context

    b = REGISTRY["fmu"].from_params("bench", {"path": str(fmu)})
    rng = np.random.default_rng(seed)
    us = [{p.name: rng.uniform(-1, 1, p.size) for p in b.input_ports()} for _ in range(steps)]
    ts = b.sample_time
    best = float("inf")
    for _ in range(repeat):
        b.start(0.0)
        try:
            t0 = time.perf_counter()
            for k in range(steps):
                ctx = Context(k * ts, float(k), None, np.zeros(0), us[k], None, ts)
                b.outputs(ctx)
                b.update(ctx)
            best = min(best, time.perf_counter() - t0)
        finally:
            b.stop()
    return steps / best


def measure(path: Path, name: str, label: str, steps: int, repeat: int, work: Path) -> list[tuple[str, float, str]]:
    diagram, block = block_diagram(path, name, steps)
    fmu = export_fmu(block, work / f"{name}.fmu")
    native, where = engine_rate(diagram, repeat)
    via_fmpy = fmpy_rate(fmu, steps, repeat)
    direct = block_rate(fmu, steps, repeat)
    imported_steps = min(steps, 5000)
    imp_diagram, _ = block_diagram(path, name, imported_steps,
                                   {"type": "fmu", "path": str(fmu)})
    imported, imp_where = engine_rate(imp_diagram, 1)
    interp_steps = min(steps, 2000)  # the interpreted path costs ~1 ms per tick
    interp_diagram, _ = block_diagram(path, name, interp_steps, {"type": "fmu", "path": str(fmu), "native": False})
    interpreted, interp_where = engine_rate(interp_diagram, 1)
    # same results: the imported FMU in the diagram against the native block, sample for sample
    short, _ = block_diagram(path, name, imported_steps)
    want = compile_system(build_system(short)).run()
    got = compile_system(build_system(imp_diagram)).run()
    diff = max(float(np.max(np.abs(got.signals[k] - want.signals[k]))) for k in want.signals)
    return [(f"{label}: engine, {where} path", native, ""),
            (f"{label}: exported FMU via fmpy FMU2Slave", via_fmpy, f"{fmu.stat().st_size / 1024:.0f} kB"),
            (f"{label}: FMU as an 'fmu' block, outputs + update called directly", direct, ""),
            (f"{label}: FMU as an 'fmu' block in a diagram ({imp_where})", imported,
             f"max |imported - native| = {diff:.3g}"),
            (f"{label}: FMU as an 'fmu' block in a diagram, native: false ({interp_where})", interpreted, "")]


def export_rows(work: Path, repeat: int) -> list[tuple[str, float, str]]:
    """Whole-diagram FMUs run by fmpy against ``coordsim run`` (see the module docstring)."""
    import fmpy

    from coordsim.engine.simulate import simulate
    from coordsim.fmus.me_export import export_model_exchange

    cases = [("ch7 thermal PI loop", ROOT / "diagrams" / "ch7_thermal_pi.yaml", 31992.0, "cs"),
             ("ch3 computed-torque arm", ROOT / "diagrams" / "ch3_robot_computed_torque.yaml", 30.0, "cs"),
             ("ch3 computed-torque arm", ROOT / "diagrams" / "ch3_robot_computed_torque.yaml", 30.0, "me")]
    rows = []
    for label, path, duration, kind in cases:
        over = {"simulation.duration": duration}
        fmu = work / f"{path.stem}_{kind}.fmu"
        if kind == "cs":
            export_diagram(path, fmu, overrides=over)
        else:
            export_model_exchange(path, fmu, overrides=over)
        ref = simulate(load_diagram(path, over))
        h = ref.info["base_tick_s"]
        opts = dict(stop_time=duration, output_interval=h)
        if kind == "me":
            opts.update(fmi_type="ModelExchange", record_events=False, relative_tolerance=1e-10)
        best, res = np.inf, None
        for _ in range(repeat):
            t0 = time.perf_counter()
            res = fmpy.simulate_fmu(str(fmu), **opts)
            best = min(best, time.perf_counter() - t0)
        worst = 0.0
        for name, values in ref.signals.items():
            want = np.reshape(values, (len(ref.t), -1))
            got = (np.reshape(res[name], (len(res), -1)) if name in res.dtype.names
                   else np.column_stack([res[f"{name}[{i + 1}]"] for i in range(want.shape[1])]))
            worst = max(worst, float(np.abs(got - want).max() / max(1.0, np.abs(want).max())))
        engine = min(_timed(lambda: simulate(load_diagram(path, over))) for _ in range(repeat))
        what = "co-simulation FMU" if kind == "cs" else "model-exchange FMU (CVODE)"
        rows.append((f"{label}: whole diagram as {what} via fmpy.simulate_fmu", len(ref.t) / best,
                     f"max |FMU - coordsim run| / max(1, |y|) = {worst:.2e}"))
        rows.append((f"{label}: coordsim run of the same diagram (run time, compile excluded)", len(ref.t) / engine, ""))
    return rows


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=20000)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--nnbc", action="store_true", help="also the NNBC of ch7_two_robots_nnbc.yaml (slow export)")
    args = ap.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="coordsim-fmu-bench-") as tmp:
        work = Path(tmp)
        rows = measure(ROOT / "diagrams" / "ch7_thermal_nn.yaml", "nn", "ch7 NN controller", args.steps,
                       args.repeat, work)
        gain = REGISTRY["gain"].from_params("gain", {"k": 2.0}, 0.01)
        trivial = fmpy_rate(export_fmu(gain, work / "gain.fmu"), args.steps, args.repeat)
        rows.append(("trivial FMU (one gain) via fmpy FMU2Slave", trivial, ""))
        if args.nnbc:
            rows += measure(ROOT / "diagrams" / "ch7_two_robots_nnbc.yaml", "nnbc", "ch7 NNBC", args.steps,
                            args.repeat, work)
        rows += export_rows(work, args.repeat)
    width = max(len(r[0]) for r in rows)
    print(f"{'':<{width}}  {'steps/s':>12}  {'us/step':>9}")
    for label, rate, note in rows:
        print(f"{label:<{width}}  {rate:>12,.0f}  {1e6 / rate:>9.2f}  {note}")
    by = {r[0]: r[1] for r in rows}

    def ratio(a, b):
        return by[a] / by[b]

    print()
    for label in ("ch7 NN controller", "ch7 NNBC"):
        keys = [k for k in by if k.startswith(label + ":")]
        if not keys:
            continue
        native, fmpy_, direct, imported, interpreted = keys
        print(f"{label}: fmu block called from Python (outputs + update): {1e6 / by[direct]:.1f} us/step = "
              f"{by[fmpy_] / by[direct]:.2f} x fmpy's own loop")
        per_step = by[fmpy_] / by[imported]  # the diagram's cost per step over fmpy's own loop
        print(f"{label}: fmu block in a diagram: {1e6 / by[imported]:.1f} us/step = {per_step:.2f} x fmpy's own loop "
              f"(target <= 1: {'target met' if per_step <= 1 else 'TARGET MISSED'})")
        speedup = ratio(imported, interpreted)
        print(f"{label}: fmu block in a diagram, compiled / interpreted path = {speedup:.0f}x "
              f"(target >= 10: {'target met' if speedup >= 10 else 'TARGET MISSED'})")
        print(f"{label}: engine native / FMU via fmpy = {ratio(native, fmpy_):.1f}x; "
              f"FMU via fmpy / trivial FMU via fmpy = {by[fmpy_] / trivial:.2f} (1: fmpy's call cost dominates); "
              f"FMU via fmpy / fmu block = {ratio(fmpy_, direct):.1f}x; "
              f"fmu block / fmu block in a diagram = {ratio(direct, imported):.1f}x")
    return 0


if __name__ == "__main__":
    sys.exit(main())
