"""The ``coordsim`` command line. Each subcommand calls one library function.

Exit codes: 0 success, 1 invalid diagram or arguments, 2 runtime failure (divergence,
compilation or numerical failure).
"""
from __future__ import annotations

import argparse
import json
import os
import signal
import sys
from pathlib import Path

if __package__ in (None, ""):  # `python cli.py ...` from a checkout: make the package importable
    _root = Path(__file__).resolve().parent
    try:
        import coordsim  # noqa: F401
    except ImportError:
        import importlib.util

        _spec = importlib.util.spec_from_file_location("coordsim", _root / "__init__.py",
                                                       submodule_search_locations=[str(_root)])
        _mod = importlib.util.module_from_spec(_spec)
        sys.modules["coordsim"] = _mod
        _spec.loader.exec_module(_mod)

EXIT_OK, EXIT_INVALID, EXIT_RUNTIME = 0, 1, 2


def _print_metrics(metrics: dict, out, specs=()) -> None:
    """The metrics, each with what it measures (kind, signal, reference, windows) when known."""
    if not metrics:
        return
    about = {}
    for m in specs:
        text = f"{m.kind} of {m.signal}" + (f" against {m.reference}" if m.reference is not None else "")
        wins = [w for w in m.windows if w != (None, None)]
        if wins:
            text += ", windows " + ", ".join(f"[{a:g}, {b:g})" for a, b in wins) + f" {m.unit}"
        about[m.name] = text
    values = {name: _fmt(value) for name, value in metrics.items()}
    width, vwidth = max(len(k) for k in metrics), max(len(v) for v in values.values())
    print("metrics:", file=out)
    for name, value in values.items():
        line = f"  {name:<{width}}  {value:<{vwidth}}"
        print((line + f"  ({about[name]})" if name in about else line).rstrip(), file=out)


def _fmt(value) -> str:
    if isinstance(value, list):
        return "  ".join(_fmt(v) for v in value)
    if isinstance(value, float):
        return f"{value:.6g}"
    return str(value)


def _check_output_folder(path: Path) -> None:
    """An output folder must be a folder or not exist yet (before anything is run)."""
    from coordsim.engine.errors import DiagramError, Problem

    for p in (path, *path.parents):
        if p.exists():
            if not p.is_dir():
                raise DiagramError(Problem(None, f"-o: '{p}' exists and is not a folder"
                                                 + ("" if p == path else f" (needed for '{path}')")))
            break


def _record_invocation(res, args) -> None:
    """What ``run.json`` says about how the run was asked for: the command line and overrides."""
    res.info["command"] = ["coordsim", *sys.argv[1:]]
    res.info["overrides"] = list(args.set or [])


def _results_folder(diagram) -> Path:
    """``results/<name>``: the default results folder of a diagram (see results.default_folder)."""
    from coordsim.engine.results import default_folder

    return default_folder(diagram.name, diagram.path)


def _status(args):
    """``say(step)``: a status line on stderr before a step that may take a while (loading,
    compiling, running, writing) when stderr is a terminal or with --progress; None with -q."""
    if getattr(args, "quiet", False) or not (getattr(args, "progress", False) or sys.stderr.isatty()):
        return None

    def say(step: str) -> None:
        print(f"{step} ...", file=sys.stderr, flush=True)

    return say


def _results_folder_of_file(path: str) -> Path:
    """:func:`_results_folder` of the diagram file at ``path`` from its ``name:`` alone, before
    it is read in full (an unreadable file falls back to its stem; reading it reports why)."""
    from types import SimpleNamespace

    import yaml

    try:
        with open(path) as fh:
            raw = yaml.safe_load(fh)
        name = raw.get("name") if isinstance(raw, dict) else None
    except (OSError, yaml.YAMLError):
        name = None
    return _results_folder(SimpleNamespace(name=name if isinstance(name, str) and name else Path(path).stem,
                                           path=path))


def cmd_run(args) -> int:
    say = _status(args)
    if say is not None:
        say(f"loading {args.diagram}")
    from coordsim.engine.diagram.reader import parse_overrides
    from coordsim.engine.validate import load as load_checked
    from coordsim.engine.errors import SimulationError
    from coordsim.engine.isolation import (RunInterrupted, RunTerminated, crash_report, in_process_blocks,
                                           stuck_call_watchdog)
    from coordsim.engine.simulate import simulate

    from coordsim.engine.results import results_lock

    overrides = parse_overrides(args.set or [])
    diagram = load_checked(args.diagram, overrides)  # reading and block problems reported together
    out_dir = Path(args.output) if args.output else _results_folder(diagram)
    _check_output_folder(out_dir)
    with results_lock(out_dir):  # held for the whole run: a second run into the folder is refused now
        try:
            # a segfault: where, and the advice to isolate; a Ctrl-C while a block's call never returns: exit
            in_process = in_process_blocks(diagram)
            with crash_report(in_process), stuck_call_watchdog(in_process):
                res = simulate(diagram, seed=args.seed, progress=True if args.progress else (False if args.quiet else None),
                               jit=args.jit, status=say)
        except SimulationError as err:  # divergence, a failing block or solver: keep what was computed
            if err.results is not None:
                _record_invocation(err.results, args)
                err.results.write(out_dir, plot=not args.no_plot)
                n = err.results.info.get("ticks", 0)
                upto = f"up to t = {(n - 1) * err.results.info['base_tick_s']:.6g} s" if n else "(none: the first tick failed)"
                print(f"partial results {upto} written to {out_dir}", file=sys.stderr)
            raise
        except (RunInterrupted, RunTerminated) as intr:  # Ctrl-C, SIGTERM: keep what was computed (run.json
            # status interrupted), exit 130 / 143; after a SIGTERM without the plot, to be gone soon
            if intr.results is not None:
                _record_invocation(intr.results, args)
                intr.results.write(out_dir, plot=not args.no_plot and isinstance(intr, RunInterrupted))
                n = intr.results.info.get("ticks", 0)
                upto = f"up to t = {(n - 1) * intr.results.info['base_tick_s']:.6g} s" if n else "(none)"
                print(f"partial results {upto} written to {out_dir}", file=sys.stderr)
            raise
        _record_invocation(res, args)
        if say is not None:
            say(f"writing {out_dir}/")
        res.write(out_dir, plot=not args.no_plot)
    info = res.info
    print(f"{diagram.name}: {info['ticks']} samples every {info['base_tick_s']:g} s, "
          f"t = 0 to {(info['ticks'] - 1) * info['base_tick_s']:g} s")
    how = {"native": "compiled to native C", "vm": "on the CasADi virtual machine",
           "interpreted": "interpreted (plain-Python blocks)"}.get(info["path"], info["path"])
    print(f"  path: {info['path']} ({how}), compile {info['compile_time_s']:.3f} s, run {info['run_time_s']:.3f} s")
    for note in info.get("notes", []):
        print(f"  note: {note}")
    if info.get("unwired_inputs"):  # inputs left unconnected run at their defaults (an FMU's start values)
        print("  unwired inputs at their start values: " + ", ".join(
            f"{k} = {', '.join(f'{v:g}' for v in vals)}" for k, vals in info["unwired_inputs"].items()))
    if info.get("terminated"):  # a normal end before the duration
        end = info["terminated"]
        print(f"  ended: {info['status']} (block '{end['block']}') at t = {end['time']:.9g} s: {end['reason']}")
    _print_metrics(res.metrics, sys.stdout, diagram.metrics)
    print(f"results: {out_dir}/")
    if args.json:  # the records of metrics.json, on one line
        print(json.dumps(res.metric_records()))
    return EXIT_OK


def cmd_validate(args) -> int:
    from coordsim.engine.diagram.reader import parse_overrides
    from coordsim.engine.errors import DiagramError
    from coordsim.engine.validate import check

    overrides = parse_overrides(args.set or [])
    ok, internal = True, False
    for path in args.diagrams:
        try:
            v = check(path, overrides)
        except DiagramError as exc:  # raised rather than returned: still this file's problems
            print(f"{path}: {exc}", file=sys.stderr)
            ok = False
            continue
        except Exception as exc:  # a bug of ours in this file: say so, and go on with the next files
            import traceback
            print(f"{path}: internal error: {type(exc).__name__}: {exc}\n(please report this with the diagram; "
                  f"details follow)", file=sys.stderr)
            traceback.print_exc(limit=-3, file=sys.stderr)
            ok, internal = False, True
            continue
        if v.problems:  # report every file, then fail
            print(f"{path}: {DiagramError(v.problems)}", file=sys.stderr)
            ok = False
            continue
        d, system = v.diagram, v.system
        if v.part:
            print(f"{path}: ok, a sub-diagram ({len(system.blocks)} blocks, inputs: "
                  f"{', '.join(d.exposed_inputs) or 'none'}; outputs: {', '.join(d.exposed_outputs) or 'none'})")
        else:
            kind = "compiled" if system.symbolic else "interpreted"
            print(f"{path}: ok ({len(system.blocks)} blocks, {len(system.source)} connections, {kind} path)")
    return EXIT_RUNTIME if internal else EXIT_OK if ok else EXIT_INVALID


def cmd_graph(args) -> int:
    from coordsim.engine.build import build_system
    from coordsim.engine.diagram.reader import load_diagram
    from coordsim.engine.report.graph import draw_system

    diagram = load_diagram(args.diagram)
    system = build_system(diagram)
    out = Path(args.output) if args.output else _results_folder(diagram) / "graph.svg"
    if out.is_dir():
        from coordsim.engine.errors import DiagramError, Problem
        raise DiagramError(Problem(None, f"-o: '{out}' is a folder; give the picture's file name (.svg, .png, .pdf)"))
    _check_output_folder(out.parent)
    draw_system(system, out)
    print(f"wrote {out} ({len(system.blocks)} blocks, {len(system.source)} connections)")
    return EXIT_OK


def cmd_schema(args) -> int:
    from coordsim.engine.diagram.schema import diagram_markdown, diagram_schema

    text = diagram_markdown().rstrip("\n") if args.markdown else json.dumps(diagram_schema(), indent=2)
    if args.output:
        Path(args.output).write_text(text + "\n")
        print(f"wrote {args.output}")
    else:
        print(text)
    return EXIT_OK


def cmd_blocks(args) -> int:
    from coordsim.engine.build import REGISTRY

    if args.type and args.type not in REGISTRY:
        from coordsim.engine.errors import DiagramError, Problem, did_you_mean
        raise DiagramError(Problem(None, f"unknown block type '{args.type}'"
                                   + did_you_mean(args.type, list(REGISTRY), "; `coordsim blocks` lists them")))
    for name in sorted(REGISTRY):
        cls = REGISTRY[name]
        if args.type and name != args.type:
            continue
        doc = (cls.__doc__ or "").strip()
        first = doc.splitlines()[0] if doc else ""
        print(f"{name:<24} [{cls.TIME_DOMAIN}] {first}")
        if args.type:
            print()
            print(doc)
            print("\nparameters:")
            for p in cls.PARAMS:
                default = "required" if p.required else f"default {p.default!r}"
                bounds = "".join(f", {op} {v:g}" for op, v in ((">=", p.minimum), ("<=", p.maximum)) if v is not None)
                print(f"  {p.name:<18} {p.kind:<7} {default}{bounds}  {p.doc}")
    return EXIT_OK


def cmd_reproduce(args) -> int:
    import coordsim
    from coordsim.engine.reproduce.reproduce import format_table, reproduce, seed_diagrams, write_json, write_markdown

    root = Path(coordsim.__file__).resolve().parent
    paths = [Path(p) for p in args.diagrams] or seed_diagrams(root)
    out = Path(args.output)
    _check_output_folder(out.parent)  # before the runs, not after them
    if args.json:
        _check_output_folder(Path(args.json).parent)
        if Path(args.json).is_dir():
            from coordsim.engine.errors import DiagramError, Problem
            raise DiagramError(Problem(None, f"--json: '{args.json}' is a folder; give the file's name (.json)"))
    if out.is_dir():
        from coordsim.engine.errors import DiagramError, Problem
        raise DiagramError(Problem(None, f"-o: '{out}' is a folder; give the report's file name (.md)"))
    rep = reproduce(paths, only=args.only,
                    progress=(lambda msg: print(f"running {msg}", file=sys.stderr)) if not args.quiet else None)
    if not rep.rows:
        from coordsim.engine.errors import DiagramError, Problem
        why = f" matching '{args.only}'" if args.only else ""
        raise DiagramError(Problem(None, f"no reproduce case{why} in {', '.join(map(str, paths))} "
                                         f"(a diagram needs a 'reproduce:' section)"))
    print(format_table(rep))
    plots = write_markdown(rep, out)
    print(f"\nreport: {out}" + (f" (plots in {out.parent / (out.stem + '_figures')})" if plots else ""))
    if args.json:
        print(f"figures and claims as JSON: {write_json(rep, Path(args.json))}")
    failed = rep.failed
    if failed:
        print(f"{len(failed)} figure(s) could not be computed", file=sys.stderr)
        return EXIT_RUNTIME
    if args.check and not all(c.as_recorded for c in rep.claims):
        print("--check: a claim's verdict differs from the one its diagram records", file=sys.stderr)
        return EXIT_RUNTIME
    return EXIT_OK


def cmd_export_fmu(args) -> int:
    from coordsim.engine.diagram.reader import parse_overrides
    from coordsim.fmus.export import export_block, export_diagram, export_subsystem

    overrides = parse_overrides(args.set or [])
    name = args.block or args.subsystem or Path(args.diagram).stem
    out = Path(args.output or f"{name.replace('/', '_')}.fmu")
    if out.is_dir():
        from coordsim.engine.errors import DiagramError, Problem
        raise DiagramError(Problem(None, f"-o: '{out}' is a folder; give the FMU file name"))
    _check_output_folder(out.parent)
    interface = "model exchange" if args.me else "co-simulation"
    if args.me:
        from coordsim.engine.errors import DiagramError, Problem
        from coordsim.fmus.me_export import export_model_exchange

        if args.subsystem:
            raise DiagramError(Problem(None, "--me: export a whole diagram or a --block as model exchange, "
                                             "not a --subsystem"))
        export_model_exchange(args.diagram, out, args.fmi, block=args.block, overrides=overrides)
        what = f"block '{name}'" if args.block else f"diagram '{name}'"
    elif args.block:
        params = None if args.parameter is None else [p.split(".")[-1] for p in args.parameter]
        export_block(args.diagram, args.block, out, args.fmi, overrides=overrides, parameters=params)
        what = f"block '{name}'"
    elif args.subsystem:
        if args.parameter:
            from coordsim.engine.errors import DiagramError, Problem
            raise DiagramError(Problem(None, "--parameter: give it with a whole diagram or a --block, not a --subsystem"))
        export_subsystem(args.diagram, args.subsystem, out, args.fmi, overrides=overrides)
        what = f"sub-diagram '{name}'"
    else:
        export_diagram(args.diagram, out, args.fmi, overrides=overrides, parameters=args.parameter or ())
        what = f"diagram '{name}'"
    print(f"wrote {out} (FMI {args.fmi} {interface}, {what})")
    return EXIT_OK


def _parse_seeds(text: str | None) -> list[int] | None:
    from coordsim.engine.errors import DiagramError, Problem

    if text is None:
        return None
    try:
        if ":" in text:
            a, b = text.split(":", 1)  # both ends included, as in --grid start:stop:num
            first, last = int(a), int(b)
            from coordsim.engine.sweep.sweep import MAX_RUNS
            seeds = list(range(first, last + 1)) if last - first + 1 <= MAX_RUNS else None
        else:
            seeds = [int(x) for x in text.split(",") if x.strip()]
    except ValueError:
        seeds = []
    if seeds is None:  # refused before the list is built
        raise DiagramError(Problem(None, f"--seeds '{text}' gives {last - first + 1:,} seeds, more than the limit "
                                         f"of {MAX_RUNS:,} runs per sweep"))
    if not seeds or min(seeds) < 0:
        raise DiagramError(Problem(None, f"--seeds expects non-negative integers '0,1,2' or a range 'first:last' "
                                         f"(both included), got '{text}'"))
    return seeds


def cmd_sweep(args) -> int:
    from coordsim.engine.diagram.reader import parse_overrides
    from coordsim.engine.errors import DiagramError, Problem
    from coordsim.engine.sweep.sweep import (
        combine,
        grid,
        make_executor,
        monte_carlo_summary,
        parse_assignment,
        parse_distribution,
        parse_values,
        random_points,
        sweep,
    )

    axes = dict(parse_assignment(a) for a in args.grid or [])
    dists = dict(parse_assignment(a) for a in args.random or [])
    named = [parse_assignment(a)[0] for a in (args.grid or []) + (args.random or [])]
    twice = sorted({k for k in named if named.count(k) > 1})
    if twice:
        raise DiagramError(Problem(None, f"parameter '{twice[0]}' is given by more than one --grid/--random axis; "
                                         f"give each parameter one axis (values: a,b,c)"))
    pts_grid = grid({k: parse_values(v) for k, v in axes.items()}) if axes else [{}]
    pts_rand = (random_points({k: parse_distribution(v) for k, v in dists.items()}, args.samples, args.sample_seed)
                if dists else [{}])
    points = combine(pts_grid, pts_rand)
    seeds = _parse_seeds(args.seeds)
    quantiles = None
    if args.monte_carlo:
        if seeds is None or len(seeds) < 2:
            raise DiagramError(Problem(None, "--monte-carlo needs --seeds with at least two seeds, e.g. --seeds 0:199"))
        try:
            quantiles = [float(q) for q in args.quantiles.split(",") if q.strip()]
        except ValueError:
            raise DiagramError(Problem(None, f"--quantiles expects numbers in [0, 1], got '{args.quantiles}'")) from None
        from coordsim.engine.diagram.reader import load_diagram
        names = [m.name for m in load_diagram(args.diagram).metrics]
        if args.metric not in names:
            raise DiagramError(Problem(None, f"--metric: the diagram has no metric '{args.metric}' "
                                             f"(metrics: {', '.join(names) or 'none'})"))
    out = Path(args.output) if args.output else _results_folder_of_file(args.diagram) / "sweep"
    csv_path = None
    if out.suffix.lower() in (".csv", ".parquet"):  # -o is the folder of the Parquet parts, nothing else
        raise DiagramError(Problem(None, f"-o '{out}': -o names the sweep's results folder (its Parquet parts); "
                                         f"for a CSV table give --csv {out} (with -o FOLDER or the default folder)"))
    if args.csv is not None:
        csv_path = Path(args.csv) if args.csv else out / "sweep.csv"
    _check_output_folder(out)
    if csv_path is not None:
        _check_output_folder(csv_path.parent)
    show = not args.quiet and (args.progress or sys.stderr.isatty())
    ex = None
    if args.executor or args.scheduler:
        ex = make_executor(args.executor, args.workers, scheduler=args.scheduler, retries=args.retries)
    try:
        res = sweep(args.diagram, points, seeds=seeds, base=parse_overrides(args.set or []), executor=ex,
                    workers=args.workers, jit=args.jit or "auto", progress=True if show else None, csv_path=csv_path,
                    mode=args.path, results_dir=out, resume=args.resume, overwrite=args.overwrite,
                    batch_size=args.batch_size)
    finally:
        if ex is not None:
            ex.close()
    if not args.quiet:
        print(res.format_table(max_rows=args.rows))
    counts = res.counts()
    info = res.info
    resumed = f", {info['resumed']} from an earlier run" if info["resumed"] else ""
    print(f"{info['runs']} runs ({info['configurations']} configurations, {info['workers']} worker(s), "
          f"{info['executor']}{resumed}) in {res.wall_time_s:.2f} s: {counts['ok']} ok, {counts['diverged']} diverged, "
          f"{counts['error']} error")
    print(f"path: {info['path_detail']}")
    if seeds is not None and len(set(seeds)) > 1 and _seeds_changed_nothing(res.rows, set(named)):
        print(f"note: at every point all {len(set(seeds))} seeds gave the same metrics: the diagram draws no "
              f"noise (or none that reaches a metric), so --seeds repeated identical runs")
    for r in [r for r in res.rows if r["status"] == "error"][:3]:
        print(f"  run {r['index']} (seed {r['seed']}): {r['message']}", file=sys.stderr)
    if info["lost"]:
        print(f"  {info['lost']} run(s) lost with their workers were not stored: --resume runs them again",
              file=sys.stderr)
    print(f"table: {out}/ (Parquet parts)" + (f", {csv_path}" if csv_path else ""))
    if args.monte_carlo:
        mc = monte_carlo_summary(res, args.metric, quantiles)
        print(f"\nMonte-Carlo over {len(seeds)} seeds per point: P(unstable) = diverged / (ok + diverged) "
              f"[95 % Wilson interval]; {args.metric} quantiles over the stable runs")
        print(mc.format_table())
        for note in mc.notes:
            print(f"note: {note}")
        mc_path = mc.write_csv(out / "monte_carlo.csv")
        print(f"summary: {mc_path}")
    return EXIT_RUNTIME if counts["error"] else EXIT_OK


def _seeds_changed_nothing(rows: list, params: set) -> bool:
    """True when, at every parameter point with two or more finished runs, the runs of all
    seeds have equal metrics (and there is at least one such point)."""
    fixed = {"run_id", "index", "seed", "status", "message", "wall_time_s", "compile_time_s", "diverged_at_s",
             "worker"}
    by_point: dict = {}
    for r in rows:
        if r.get("status") == "ok":
            metrics = tuple((k, r[k]) for k in sorted(r) if k not in fixed and k not in params)
            by_point.setdefault(r["index"], set()).add(metrics)
    counts = {}
    for r in rows:
        if r.get("status") == "ok":
            counts[r["index"]] = counts.get(r["index"], 0) + 1
    compared = [i for i, n in counts.items() if n >= 2]
    return bool(compared) and all(len(by_point[i]) == 1 for i in compared)


def cmd_report(args) -> int:
    from coordsim.engine.report.report import report
    from coordsim.engine.sweep.sweep import make_executor

    say = None if args.quiet else (lambda msg: print(f"report: {msg}", file=sys.stderr))
    with make_executor(args.executor, args.workers) as ex:
        out = Path(args.output) if args.output else _results_folder_of_file(args.diagram) / "report"
        rep = report(args.diagram, out, executor=ex, jit=args.jit or "auto", progress=say)
    for line in rep.summary_lines():
        print(line)
    if rep.checks:
        n_ok = sum(c.agree for c in rep.checks)
        print(f"cross-check: simulation and analysis agree on {n_ok} of {len(rep.checks)} checks"
              + ("" if rep.agree else " (see the report)"))
    print(f"report: {rep.files['markdown']} and {rep.files['html']} ({rep.seconds:.1f} s)")
    return EXIT_RUNTIME if args.check and rep.agree is False else EXIT_OK


def build_parser() -> argparse.ArgumentParser:
    import coordsim

    ap = _Parser(prog="coordsim", description="Block-diagram co-simulation for coordinated systems.")
    ap.add_argument("--version", action="version", version=f"coordsim {coordsim.__version__}")
    sub = ap.add_subparsers(dest="command", required=True, parser_class=_Parser)

    p = sub.add_parser("run", help="simulate a diagram, print its metrics and write a results folder")
    p.add_argument("diagram")
    p.add_argument("--set", action="append", metavar="BLOCK.PARAM=VALUE", help="override a parameter (repeatable)")
    p.add_argument("-o", "--output", help="results folder (default results/<name>, the diagram's name:)")
    p.add_argument("--seed", type=_non_negative_int, help="noise seed (default simulation.seed)")
    p.add_argument("--jit", choices=("auto", "on", "off"), help="compile the step function to C")
    p.add_argument("--progress", action="store_true",
                   help="show the status lines and a progress bar also when stderr is no terminal, the bar "
                        "from the start (on a terminal both are shown, the bar once a run takes 2 s)")
    p.add_argument("-q", "--quiet", action="store_true", help="no status lines, no progress bar")
    p.add_argument("--no-plot", action="store_true", help="do not write signals.png")
    p.add_argument("--json", action="store_true",
                   help="also print the metrics as one JSON line: the records of metrics.json")
    p.set_defaults(func=cmd_run)

    p = sub.add_parser("validate", help="check diagrams; report every problem; run nothing")
    p.add_argument("diagrams", nargs="+")
    p.add_argument("--set", action="append", metavar="BLOCK.PARAM=VALUE")
    p.set_defaults(func=cmd_validate)

    p = sub.add_parser("graph", help="draw a diagram (blocks, ports, connections, sample times) as SVG/PNG/PDF",
                       description="Lay the diagram out with Graphviz (the 'dot' program must be installed): "
                                   "signals left to right, feedback connections routed back, sub-diagrams "
                                   "boxed, blocks coloured by time domain.")
    p.add_argument("diagram")
    p.add_argument("-o", "--output", help="output file: .svg, .png, .pdf, or .dot for the Graphviz text "
                                          "(default results/<name>/graph.svg)")
    p.set_defaults(func=cmd_graph)

    p = sub.add_parser("schema", help="print the JSON Schema of the diagram format (--markdown: its reference page)")
    p.add_argument("--markdown", action="store_true",
                   help="the reference page of every section instead (the source of docs/format.md)")
    p.add_argument("-o", "--output")
    p.set_defaults(func=cmd_schema)

    p = sub.add_parser("reproduce", help="run the seed's experiments; print our figures beside the seed's")
    p.add_argument("diagrams", nargs="*", help="diagrams with a 'reproduce' section (default: all bundled)")
    p.add_argument("--only", help="only experiments, cases or files whose name contains this text")
    p.add_argument("-o", "--output", default="results/reproduce.md",
                   help="Markdown report (default %(default)s); its plots go to <stem>_figures/ beside it")
    p.add_argument("--check", action="store_true",
                   help="exit 2 unless every claim's verdict is the one its diagram records (holds, or "
                        "'expected: fails' with the reason)")
    p.add_argument("--json", metavar="FILE",
                   help="also write every figure (experiment, case, figure, ours, seed, ratio) and every claim "
                        "(text, source, verdict, recorded verdict, reason) to FILE as JSON")
    p.add_argument("-q", "--quiet", action="store_true")
    p.set_defaults(func=cmd_reproduce)

    p = sub.add_parser("export-fmu", help="export a block, a sub-diagram or a whole diagram as a native FMU",
                       description="Write a whole diagram (default: the engine's tick inside, continuous states "
                                   "integrated by its RK4; outputs its logged signals), one block (--block; a "
                                   "continuous or stateless block gets the diagram's base tick) or a sub-diagram "
                                   "(--subsystem: a block of type 'diagram'; its exposed inputs and outputs become "
                                   "the FMU's ports) as an FMI co-simulation FMU with a native binary and its C "
                                   "sources; --me writes a model-exchange FMU of the diagram or block "
                                   "instead, with exact directional derivatives.")
    p.add_argument("diagram")
    what = p.add_mutually_exclusive_group()
    what.add_argument("--block", help="name of the block to export")
    what.add_argument("--subsystem", metavar="NAME", help="name of the sub-diagram block to export")
    p.add_argument("-o", "--output", help="output .fmu (default <NAME>.fmu, NAME the block or the diagram file)")
    p.add_argument("--fmi", choices=("2.0", "3.0"), default="2.0", help="FMI version (default %(default)s)")
    p.add_argument("--me", action="store_true", help="model exchange instead of co-simulation")
    p.add_argument("--set", action="append", metavar="BLOCK.PARAM=VALUE",
                   help="override a parameter before exporting (repeatable)")
    p.add_argument("--parameter", action="append", metavar="BLOCK.PARAM",
                   help="expose this parameter as an FMU parameter (repeatable; whole diagram: none by default, "
                        "--block: every numeric parameter the FMU can follow by default)")
    p.set_defaults(func=cmd_export_fmu)

    p = sub.add_parser("sweep", help="run a diagram over a grid or random sample of parameters; one table",
                       description="Run a diagram once per parameter point (and seed) and write one row per run "
                                   "(parameters, seed, metrics, status ok/diverged/error, wall time) to a folder "
                                   "of Parquet parts, one per finished batch, so that --resume continues an "
                                   "interrupted sweep. When only tunable parameters (e.g. a computing delay's "
                                   "distribution) and seeds vary, the diagram is compiled once and runs go in "
                                   "native batches. Exit 2 when a run ended in error.")
    p.add_argument("diagram")
    p.add_argument("--grid", action="append", metavar="BLOCK.PARAM=VALUES",
                   help="grid axis: values '0,0.005,0.01' or 'start:stop:num' (repeatable; Cartesian product)")
    p.add_argument("--random", action="append", metavar="BLOCK.PARAM=DIST",
                   help="random axis: uniform(a,b), loguniform(a,b), normal(m,s), randint(a,b), choice(x,y,..)")
    p.add_argument("-n", "--samples", type=_positive_int, default=10, help="random samples (default %(default)s)")
    p.add_argument("--sample-seed", type=int, default=0, help="seed of the random sample (default %(default)s)")
    p.add_argument("--seeds", help="noise seeds per point: '0,1,2' or 'first:last', both included like the ends "
                                   "of --grid start:stop:num (0:39 is 40 seeds; default simulation.seed)")
    p.add_argument("--set", action="append", metavar="BLOCK.PARAM=VALUE", help="fixed override (repeatable)")
    p.add_argument("--path", choices=("auto", "batched", "compiled"), default="auto",
                   help="batched (compile once, native batches of runs), compiled (once per configuration) or "
                        "auto (batched when only tunable parameters and seeds vary; default)")
    p.add_argument("--workers", type=_positive_int, help="parallel workers (default: all cores)")
    p.add_argument("--executor", choices=("inline", "process", "dask"),
                   help="where runs execute (default: in this process for the batched path, whose native calls "
                        "are parallel; local processes for the compiled path; dask: a local Dask cluster)")
    p.add_argument("--scheduler", metavar="tcp://HOST:PORT", help="send the batches to this Dask cluster")
    p.add_argument("--retries", type=int, default=3, help="Dask: resubmissions of a failed task (default %(default)s)")
    p.add_argument("--batch-size", type=int, help="most runs per work unit (default 256 batched, 32 compiled)")
    p.add_argument("--jit", choices=("auto", "on", "off"), help="compile to C (auto: for batches of many seeds)")
    p.add_argument("-o", "--output", help="results folder of the Parquet parts (default results/<name>/sweep, "
                                          "<name> the diagram's name:); --csv FILE adds a CSV")
    p.add_argument("--csv", nargs="?", const="", metavar="FILE",
                   help="also write the table as CSV (default FILE: <results folder>/sweep.csv)")
    p.add_argument("--resume", action="store_true",
                   help="continue the sweep stored in the results folder: runs already there are not run again")
    p.add_argument("--overwrite", action="store_true",
                   help="replace the results of an earlier sweep in the results folder (refused otherwise)")
    p.add_argument("--monte-carlo", action="store_true",
                   help="summarise per point over the seeds: probability of instability and quantiles of --metric")
    p.add_argument("--metric", default="J", help="Monte-Carlo: the cost metric (default %(default)s)")
    p.add_argument("--quantiles", default="0.05,0.25,0.5,0.75,0.95",
                   help="Monte-Carlo: quantiles of the metric (default %(default)s)")
    p.add_argument("--progress", action="store_true", help="show the progress bar also when stderr is no terminal")
    p.add_argument("--rows", type=_non_negative_int, default=30, help="rows to print (default %(default)s)")
    p.add_argument("-q", "--quiet", action="store_true")
    p.set_defaults(func=cmd_sweep)

    p = sub.add_parser("report", help="delay margins, poles, cost versus delay, loss tables and a cross-check",
                       description="Write a Markdown and HTML report with plots as the diagram's 'analysis' "
                                   "section declares (see coordsim.engine.report.report).")
    p.add_argument("diagram")
    p.add_argument("-o", "--output", help="report folder (default results/<name>/report, <name> the diagram's name:)")
    p.add_argument("--workers", type=_positive_int, help="parallel workers for the simulations (default: all cores)")
    p.add_argument("--executor", choices=("inline", "process"))
    p.add_argument("--jit", choices=("auto", "on", "off"))
    p.add_argument("--check", action="store_true", help="exit 2 when simulation and analysis disagree")
    p.add_argument("-q", "--quiet", action="store_true")
    p.set_defaults(func=cmd_report)

    p = sub.add_parser("blocks", help="list block types, or document one")
    p.add_argument("type", nargs="?")
    p.set_defaults(func=cmd_blocks)
    return ap


class _Parser(argparse.ArgumentParser):
    """Usage errors exit with 1 (invalid arguments), like invalid diagrams."""

    def error(self, message):
        self.print_usage(sys.stderr)
        self.exit(EXIT_INVALID, f"{self.prog}: error: {message}\n")


def _positive_int(text: str) -> int:
    value = _non_negative_int(text)
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {value}")
    return value


def _non_negative_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a non-negative integer, got '{text}'") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"expected a non-negative integer, got {value}")
    return value


from coordsim.engine.isolation import Terminated as _Terminated  # noqa: E402 -- SIGTERM, raised in the main
# thread so that ``finally`` blocks and context managers run; a run it stops keeps its samples (RunTerminated)


def _terminate(signum, frame):
    from coordsim.engine.isolation import note_sigterm

    note_sigterm()
    raise _Terminated()


def _interrupt(signum, frame):
    """SIGINT: recorded (so that a KeyboardInterrupt raised by a block's own code is told from
    it, :func:`coordsim.engine.isolation.user_interrupt`), then raised as KeyboardInterrupt."""
    from coordsim.engine.isolation import note_sigint

    note_sigint()
    raise KeyboardInterrupt


_interrupt.records_sigint = True


def main(argv: list[str] | None = None) -> int:
    import threading

    from coordsim.engine.errors import CoordsimError, DiagramError
    from coordsim.engine.results import ResultsFolderBusy
    from coordsim.fmus.errors import FmuNotExportable

    args = build_parser().parse_args(argv)
    in_main_thread = threading.current_thread() is threading.main_thread()
    previous = signal.signal(signal.SIGTERM, _terminate) if in_main_thread else None
    previous_int = signal.signal(signal.SIGINT, _interrupt) if in_main_thread else None
    try:
        code = _dispatch(args, CoordsimError, DiagramError, ResultsFolderBusy, FmuNotExportable)
        if argv is None and args.command == "run" and code in (130, 128 + signal.SIGTERM):
            # a run stopped by a signal has written what it keeps: end now, without the interpreter's
            # shutdown, in which a C extension's thread could still abort the process (exit -6)
            sys.stdout.flush()
            sys.stderr.flush()
            os._exit(code)
        return code
    finally:
        if in_main_thread:  # a command-line process has done its work: a SIGTERM or Ctrl-C while Python shuts
            # down (which takes a moment once matplotlib is loaded) no longer kills it half-way to its exit code
            signal.signal(signal.SIGTERM, previous if argv is not None else signal.SIG_IGN)
            signal.signal(signal.SIGINT, (previous_int if previous_int is not None else signal.default_int_handler)
                          if argv is not None else signal.SIG_IGN)


def _signal_behind(exc: BaseException) -> BaseException | None:
    """The SIGTERM or Ctrl-C behind ``exc``, if another error wraps it: a signal that lands while
    Python creates a class (an import) or inside a CasADi call comes out as RuntimeError or
    SystemError with the signal's exception as its cause or context."""
    seen = set()
    while exc is not None and id(exc) not in seen:
        seen.add(id(exc))
        if isinstance(exc, (_Terminated, KeyboardInterrupt)):
            return exc
        exc = exc.__cause__ or exc.__context__
    return None


def _signal_exit(sig: BaseException) -> int:
    if isinstance(sig, _Terminated):
        print("terminated", file=sys.stderr)
        return 128 + signal.SIGTERM
    print("interrupted", file=sys.stderr)
    return 130


def _dispatch(args, CoordsimError, DiagramError, ResultsFolderBusy, FmuNotExportable) -> int:
    """Run the command; every failure becomes a message and an exit code."""
    try:
        return args.func(args)
    except (DiagramError, FmuNotExportable, ResultsFolderBusy) as exc:  # invalid diagrams, arguments or requests
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_INVALID
    except _Terminated:  # cleanup (temporary files, locks) has run on the way out
        print("terminated", file=sys.stderr)
        return 128 + signal.SIGTERM
    except CoordsimError as exc:  # located by us (a block's own KeyboardInterrupt is its failure)
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_RUNTIME
    except BrokenPipeError:  # e.g. `coordsim schema | head`
        sys.stderr.close()
        return EXIT_OK
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
    except OSError as exc:  # an output that cannot be written, a folder where a file was expected
        target = f" '{exc.filename}'" if getattr(exc, "filename", None) else ""
        print(f"error: cannot access{target}: {exc.strerror or exc}", file=sys.stderr)
        return EXIT_RUNTIME
    except MemoryError:
        print("error: out of memory (a very long run or very large blocks?)", file=sys.stderr)
        return EXIT_RUNTIME
    except Exception as exc:  # a bug of ours: say so plainly, keep the details for a report
        if _signal_behind(exc) is not None:
            return _signal_exit(_signal_behind(exc))
        import traceback
        print(f"internal error: {type(exc).__name__}: {exc}\n(please report this with the diagram; "
              f"details follow)", file=sys.stderr)
        traceback.print_exc(limit=-3, file=sys.stderr)
        return EXIT_RUNTIME


if __name__ == "__main__":
    sys.exit(main())
