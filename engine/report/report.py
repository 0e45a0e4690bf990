"""``coordsim report``: delay margins, poles versus delay, cost versus delay, loss tables and a
self cross-check of a diagram, written as Markdown and HTML with PNG plots (seed Ch. 8).

What the report contains is declared by the diagram's ``analysis:`` section::

    analysis:
      operating_point:              # optional default of every loop's operating point (below)
        {at: initial, set: {arm.g: 0.0, servo.g: 0.0}}
      loops:                        # one margins-table column per loop
        - name: "group 1"
          break_at: cdelay          # optional: the computing_delay block (default: the diagram's one),
                                    # or a discrete block's output 'block.port'
          set: {servo.kp: 157.90, servo.kd: 18.85}   # overrides that make the diagram run this loop
          operating_point: initial  # initial (t = 0) | steady_state (end of a run) | a time t [s] (a run
                                    # up to t) | a list of times (one loop per instant) | a mapping
                                    # {at: ..., set: {overrides for the linearisation only},
                                    #  states: {block: [state values]}}
          block: servo              # optional: a block that must be on the loop (its controller)
          alpha: 0.1                # optional: performance tolerance of Eq. 8.20/8.21
          seed_bound: 0.0530        # optional: the bound the seed prints [s] (shown beside ours)
          observations:             # optional: the seed's statements, checked by analysis and simulation
            - {delay: 0.05, stable: true, source: "Sec. 8.4"}
      delay:                        # how a delay xi [s] becomes overrides of the diagram
        fraction: cdelay.delay      # a computing_delay parameter: the part of xi below Ts
        samples: hold.n             # optional: a `delay` block's n, the whole samples of xi
      cost:                         # J versus delay, like the seed's Figs. 8.2-8.7
        metric: J
        delays: {up_to_margin: 1.25, points: 11}   # or a list [s], or {from:, to:, step:}
        variants:                   # one curve per variant (e.g. with and without a coordinator)
          - {label: "without coordinator", set: {kbc.enabled: false}}
        seeds: [0]                  # optional noise seeds (J averaged over them)
      losses:                       # a table like the seed's Tables 8.2 and 8.4
        metric: J
        loop: "group 1"             # optional: that loop's `set` applies
        variants: [{label: "servo only"}]          # the table's columns
        cases:                      # its rows; `seed`: the seed's figures, one per variant
          - {label: "no output loss", seed: [92.584]}
          - {label: "lose 10 outputs at max velocity", set: {cdelay.loss_start: 12.5, cdelay.loss_count: 10}}
      cross_check:                  # simulate just below/above the predicted sampled-data margin
        set: {...}                  # overrides for the check runs (e.g. regulation at a point)
        signal: arm.q               # the loop's error is signal - reference
        reference: trajectory.y
        below: 0.95                 # fractions of the exact sampled-data margin
        above: 1.05

Every loop is the diagram's own: linearised from its blocks' CasADi equations at the operating
point and broken at the element (:mod:`~..analysis.linearize`), its margins computed by
:mod:`~..analysis.loop_margins`, each labelled approximation/exact and continuous/sampled-data:
the exact sampled-data delay margin (ZOH, fractional delay, at the element's Ts, multirate
through the period), the continuous delay margin, the Padé(2) margin, gain and phase margins,
and -- only where the linearised loop is the seed's decoupled double integrator under PD -- the
first-order bound (Eq. 8.17) and, with ``alpha``, the pole-displacement bounds (Eq. 8.21
corrected and as printed, and the exact one). The report and the console name the analysed
model (break point, continuous and discrete blocks, operating point, overrides). A loop that
cannot be linearised (no loop through the element, a block without CasADi equations, a block
not differentiable at the operating point) is a located problem of the section, which
``coordsim validate`` reports too (:func:`check_analysis`; at an operating point later than
t = 0 the point needs a run, so validate checks the loop's structure and the report the rest).

The cross-check simulates the (nonlinear) diagram with ``cross_check.set`` at delays
``below`` and ``above`` times the predicted sampled-data margin and at each observation, and
estimates the per-sample growth factor of the error envelope (:func:`estimate_growth`); the
loop is called stable in simulation when that factor is below 1 (or, when too few windows
lie in the linear range, when the envelope shrank; a diverged run is unstable). Simulation and
analysis *agree* when the verdicts match the prediction xi < margin.

The real-time section (seed Sec. 8.2.3, 8.4, 8.5; on by default, ``realtime: false`` turns it
off) gives, each figure computed by the analysis library and labelled what it is:

* Eq. 8.6 and 8.7: the exact ZOH pulse transfer function of G(s) = e^{-1.5 s}/(1 + s) at
  Ts = 1 s with a computing delay xi = 0.6 and 0.3 s (:func:`~.delay_margins.fractional_delay_c2d`
  with the delay 1.5 + xi), as gain, zeros and poles beside the seed's printed ones;
* Eq. 8.23: the KBC's worst-case iteration count of the seed's example, and for every ``kbc``
  and ``kbc_multi`` block of the diagram that of its own search (as printed, the general form
  for any K and root, and the block's unrolled bound per sample);
* Table 8.3: the perceptron operation count of the seed's example, and for every
  ``nn_predictor``, ``nn_controller`` and ``nnbc`` block (and a ``kbc_multi``'s network) its
  own (nodes as scalars, vector nodes, the equivalent scalar network);
* the measured execution time per step (outputs and update) of each of these coordinator
  blocks on this machine -- in native C (CasADi code generation and the engine's gcc
  helper, :func:`~.native.build_native`) and on the CasADi VM -- set against the hard
  deadlines: each loop's exact sampled-data margin and Eq. 8.17 bound, and the block's Ts
  (a later output is lost).

The seed's printed values of the worked examples are references only, kept in
:data:`SEED_WORKED_EXAMPLES` with their inputs; ours are computed from the inputs. Options::

    analysis:
      realtime:                     # or `realtime: false`; absent: everything on
        examples: true              # the seed's worked examples (Eq. 8.6/8.7, 8.23, Table 8.3)
        blocks: true                # Eq. 8.23 / Table 8.3 of the diagram's coordinator blocks
        timing: true                # measure the coordinator blocks' execution time
        jit: auto                   # auto: native C when a C compiler exists, and the VM;
                                    # on: native C required; off: CasADi VM only
        repeat: 200                 # timed calls per figure
        batch: 50                   # steps per call of the batched figures
        operating_point: 0.0        # inputs of the timed blocks: the diagram's signals at this
                                    # time [s] (a short simulation); null: all inputs 0

Outputs in the report folder: ``report.md``, ``report.html``, ``models.json`` (the analysed
models: each loop's block Jacobians and discrete open loop), ``poles.png``,
``cost_vs_delay.png``, ``cost_sweep.csv``, ``cross_check.csv``, ``losses.csv`` and
``execution_time.csv``.
"""
from __future__ import annotations

import functools
import html
import math
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .. import plotstyle
from ..errors import DiagramError, Problem, SourceLocation
from ..plain import to_plain

LOOP_KEYS = ("name", "break_at", "operating_point", "set", "alpha", "seed_bound", "observations", "block", "doc")
SECTION_KEYS = ("loops", "operating_point", "delay", "cost", "losses", "cross_check", "realtime", "doc")
DELAY_KEYS = ("fraction", "samples")
COST_KEYS = ("metric", "delays", "variants", "seeds")
LOSS_KEYS = ("metric", "loop", "variants", "cases", "seeds")
CHECK_KEYS = ("set", "signal", "reference", "below", "above", "window")
REALTIME_KEYS = ("examples", "blocks", "timing", "jit", "repeat", "batch", "operating_point", "doc")


# --------------------------------------------------------------------------- the section


def _loc(node, fallback: SourceLocation) -> SourceLocation:
    return getattr(node, "loc", None) or fallback


class _Checker:
    def __init__(self, path: str):
        self.path = path
        self.problems: list[Problem] = []

    def mapping(self, node, allowed, where: str, fallback) -> dict:
        loc = _loc(node, fallback)
        if not isinstance(node, dict):
            self.problems.append(Problem(loc, f"{where} must be a mapping"))
            return {}
        for k in node:
            if k not in allowed:
                kl = node.loc_of(k) if hasattr(node, "loc_of") else loc
                self.problems.append(Problem(kl, f"unknown key '{k}' in {where}; allowed: {', '.join(allowed)}"))
        return node

    def number(self, node, key, where, fallback, positive=False, required=False):
        if key not in node:
            if required:
                self.problems.append(Problem(_loc(node, fallback), f"{where} needs '{key}'"))
            return None
        v = node[key]
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or (positive and v <= 0):
            loc = node.value_loc(key) if hasattr(node, "value_loc") else _loc(node, fallback)
            kind = "positive number" if positive else "number"
            self.problems.append(Problem(loc, f"{where}: '{key}' must be a {kind}, got {v!r}"))
            return None
        return float(v)

    def overrides(self, node, key, where, fallback) -> dict:
        v = node.get(key) if isinstance(node, dict) else None
        if v is None:
            return {}
        if not isinstance(v, dict) or not all(isinstance(k, str) and "." in k for k in v):
            self.problems.append(Problem(_loc(v, _loc(node, fallback)),
                                         f"{where}: '{key}' must map block.param to a value"))
            return {}
        return to_plain(v)

    def fail(self):
        if self.problems:
            raise DiagramError(self.problems)


@dataclass(frozen=True)
class Observation:
    delay: float
    stable: bool
    source: str = ""


@dataclass
class LoopSpec:
    """A loop declared for analysis: the diagram (with ``set``) linearised at an operating point
    (``at``: "initial", a time [s] or "steady_state", with ``op_set`` overrides and ``states``)
    and broken at ``break_at`` (None: the computing_delay block). ``Ts``: the break element's
    sample time; ``linear``: the :class:`~..analysis.linearize.LinearLoop` (computed when the
    section is read for an initial operating point, by the report otherwise)."""

    name: str
    set: dict
    break_at: str | None
    Ts: float
    at: object = "initial"
    op_set: dict = field(default_factory=dict)
    states: dict | None = None
    alpha: float | None = None
    seed_bound: float | None = None
    observations: tuple = ()
    controller: str | None = None
    loc: SourceLocation | None = None
    linear: object = None

    def linearize(self, path: str):
        """The linearised loop (computed once)."""
        if self.linear is None:
            from ..analysis.linearize import linearize_loop, operating_point

            ov = {**self.set, **self.op_set}
            system, lay, op = operating_point(path, ov, self.at, self.states, self.loc)
            self.linear = linearize_loop(system, lay, op, self.break_at, self.loc, path, ov)
        return self.linear


@dataclass(frozen=True)
class Variant:
    label: str
    set: dict


@dataclass(frozen=True)
class LossCase:
    label: str
    set: dict
    seed: tuple = ()


@dataclass
class AnalysisSpec:
    """The parsed ``analysis:`` section of a diagram (see the module docstring)."""

    path: str
    loops: list
    delay: dict | None = None
    cost: dict | None = None
    losses: dict | None = None
    cross_check: dict | None = None
    realtime: dict | None = None       # None: the section is off


def read_analysis(path: str | Path) -> AnalysisSpec:
    """Load the diagram, parse and check its ``analysis:`` section (every problem at once, as
    a DiagramError); each loop is found in the diagram (with its overrides) and, at an initial
    operating point, linearised -- a loop that cannot be linearised is a located problem.
    This is the section's registered check, which ``coordsim validate`` runs;
    :func:`check_analysis` returns the same problems as a list."""
    from ..diagram.reader import load_diagram

    path = str(path)
    d = load_diagram(path)
    top = SourceLocation(path)
    sec = d.extras.get("analysis")
    if sec is None:
        raise DiagramError(Problem(top, "the diagram has no 'analysis' section: nothing to report "
                                        "(see `coordsim report --help` for its format)"))
    ck = _Checker(path)
    sec = ck.mapping(sec, SECTION_KEYS, "the analysis section", top)
    loops_raw = sec.get("loops") or []
    if not isinstance(loops_raw, list):
        ck.problems.append(Problem(_loc(loops_raw, top), "analysis 'loops' must be a list"))
        loops_raw = []
    loops = []
    names = set()
    sec_op = sec.get("operating_point", "initial")
    # the delay is the analysed variable: the loop is linearised with the parameters that carry it at 0
    dsec = sec.get("delay") if isinstance(sec.get("delay"), dict) else {}
    no_delay = {str(dsec[k]): (0 if k == "samples" else 0.0) for k in ("samples", "fraction")
                if isinstance(dsec.get(k), str) and "." in dsec[k]}
    for i, raw in enumerate(loops_raw):
        where = f"analysis loop {i + 1}"
        raw = ck.mapping(raw, LOOP_KEYS, where, top)
        if not raw:
            continue
        name = str(raw.get("name", f"loop {i + 1}"))
        if name in names:
            ck.problems.append(Problem(_loc(raw, top), f"{where}: duplicate loop name '{name}'"))
        names.add(name)
        sets = ck.overrides(raw, "set", where, top)
        alpha = ck.number(raw, "alpha", where, top, positive=True)
        seed_bound = ck.number(raw, "seed_bound", where, top, positive=True)
        obs = []
        for o in raw.get("observations") or []:
            o = ck.mapping(o, ("delay", "stable", "source"), f"{where} observation", top)
            xi = ck.number(o, "delay", f"{where} observation", top, required=True)
            if "stable" not in o or not isinstance(o.get("stable"), bool):
                ck.problems.append(Problem(_loc(o, top), f"{where} observation needs 'stable: true|false'"))
                continue
            if xi is not None:
                obs.append(Observation(xi, bool(o["stable"]), str(o.get("source", ""))))
        lloc = _loc(raw, top)
        op = _read_operating_point(raw.get("operating_point", sec_op), ck, where, lloc)
        if op is None:
            continue
        break_at = raw.get("break_at")
        if break_at is not None and not isinstance(break_at, str):
            ck.problems.append(Problem(raw.value_loc("break_at") if hasattr(raw, "value_loc") else lloc,
                                       f"{where}: 'break_at' must name a block or 'block.port'"))
            continue
        ats = op["at"] if isinstance(op["at"], list) else [op["at"]]
        for at in ats:
            lname = name if len(ats) == 1 else f"{name} (t = {at:g} s)"
            spec_ = LoopSpec(lname, sets, break_at, 0.0, at, {**no_delay, **op["set"]}, op["states"], alpha,
                             seed_bound, tuple(obs), raw.get("block"), lloc)
            if _check_loop(path, spec_, ck, where):
                loops.append(spec_)


    delay = None
    if "delay" in sec:
        dnode = ck.mapping(sec["delay"], DELAY_KEYS, "analysis 'delay'", top)
        if dnode and "fraction" not in dnode:
            ck.problems.append(Problem(_loc(dnode, top), "analysis 'delay' needs 'fraction: block.param' "
                                                         "(a computing_delay block's delay)"))
        elif dnode:
            delay = {k: str(dnode[k]) for k in DELAY_KEYS if k in dnode}
            blocks = {b.name: b for b in d.blocks}
            for k, want in (("fraction", ("computing_delay", "delay")), ("samples", ("delay", "n"))):
                if k not in delay:
                    continue
                bname, _, pname = delay[k].rpartition(".")
                b = blocks.get(bname)
                if b is None or b.type != want[0] or pname != want[1]:
                    ck.problems.append(Problem(dnode.value_loc(k) if hasattr(dnode, "value_loc") else top,
                                               f"analysis 'delay': {k} must name the '{want[1]}' parameter of a "
                                               f"{want[0]} block, got '{delay[k]}'"))
            if not ck.problems:
                delay["Ts"] = float(blocks[delay["fraction"].rpartition(".")[0]].sample_time)

    def variants(node, where):
        out = []
        raw = node.get("variants") if isinstance(node, dict) else None
        if raw is None:
            return [Variant("diagram as given", {})]
        if not isinstance(raw, list) or not raw:
            ck.problems.append(Problem(_loc(raw, top), f"{where}: 'variants' must be a non-empty list"))
            return []
        for j, v in enumerate(raw):
            v = ck.mapping(v, ("label", "set"), f"{where} variant {j + 1}", top)
            if v:
                out.append(Variant(str(v.get("label", f"variant {j + 1}")), ck.overrides(v, "set", where, top)))
        return out

    def seeds(node, where):
        s = node.get("seeds")
        if s is None:
            return None
        if not isinstance(s, list) or not s or not all(isinstance(x, int) and not isinstance(x, bool) for x in s):
            ck.problems.append(Problem(_loc(s, top), f"{where}: 'seeds' must be a list of integers"))
            return None
        return list(s)

    cost = None
    if "cost" in sec:
        cnode = ck.mapping(sec["cost"], COST_KEYS, "analysis 'cost'", top)
        if cnode:
            if "metric" not in cnode:
                ck.problems.append(Problem(_loc(cnode, top), "analysis 'cost' needs 'metric'"))
            if delay is None and "delay" not in sec:
                ck.problems.append(Problem(_loc(cnode, top), "analysis 'cost' needs the 'delay' mapping"))
            cost = {"metric": str(cnode.get("metric", "")), "delays": to_plain(cnode.get("delays")),
                    "variants": variants(cnode, "analysis 'cost'"), "seeds": seeds(cnode, "analysis 'cost'")}
            _check_delays(cost["delays"], ck, _loc(cnode, top))
    losses = None
    if "losses" in sec:
        lnode = ck.mapping(sec["losses"], LOSS_KEYS, "analysis 'losses'", top)
        if lnode:
            vs = variants(lnode, "analysis 'losses'")
            cases = []
            for j, c in enumerate(lnode.get("cases") or []):
                c = ck.mapping(c, ("label", "set", "seed"), f"analysis 'losses' case {j + 1}", top)
                if not c:
                    continue
                sv = c.get("seed") or []
                if not isinstance(sv, list) or len(sv) not in (0, len(vs)) or \
                        not all(x is None or isinstance(x, (int, float)) for x in sv):
                    ck.problems.append(Problem(_loc(c, top), f"analysis 'losses' case {j + 1}: 'seed' needs one "
                                                             f"number (or null) per variant ({len(vs)})"))
                    sv = []
                cases.append(LossCase(str(c.get("label", f"case {j + 1}")),
                                      ck.overrides(c, "set", "analysis 'losses' case", top), tuple(sv)))
            if not cases:
                ck.problems.append(Problem(_loc(lnode, top), "analysis 'losses' needs a list of 'cases'"))
            loop = lnode.get("loop")
            if loop is not None and loop not in {lp.name for lp in loops}:
                ck.problems.append(Problem(_loc(lnode, top), f"analysis 'losses': no loop named '{loop}'"))
            if "metric" not in lnode:
                ck.problems.append(Problem(_loc(lnode, top), "analysis 'losses' needs 'metric'"))
            losses = {"metric": str(lnode.get("metric", "")), "loop": loop, "variants": vs, "cases": cases,
                      "seeds": seeds(lnode, "analysis 'losses'")}
    check = None
    if "cross_check" in sec:
        xnode = ck.mapping(sec["cross_check"], CHECK_KEYS, "analysis 'cross_check'", top)
        if xnode:
            for k in ("signal", "reference"):
                if k not in xnode:
                    ck.problems.append(Problem(_loc(xnode, top), f"analysis 'cross_check' needs '{k}'"))
            below = ck.number(xnode, "below", "analysis 'cross_check'", top, positive=True)
            above = ck.number(xnode, "above", "analysis 'cross_check'", top, positive=True)
            window = ck.number(xnode, "window", "analysis 'cross_check'", top, positive=True)
            below = 0.95 if below is None else below
            above = 1.05 if above is None else above
            if not below < 1 < above:
                ck.problems.append(Problem(_loc(xnode, top), "analysis 'cross_check': need below < 1 < above"))
            if "delay" not in sec:
                ck.problems.append(Problem(_loc(xnode, top), "analysis 'cross_check' needs the 'delay' mapping"))
            check = {"set": ck.overrides(xnode, "set", "analysis 'cross_check'", top),
                     "signal": str(xnode.get("signal", "")), "reference": str(xnode.get("reference", "")),
                     "below": below, "above": above, "window": window}
    realtime = _read_realtime(sec, ck, top)
    if (cost or check) and not loops:
        ck.problems.append(Problem(top, "analysis 'cost' and 'cross_check' need at least one loop"))
    ck.fail()
    return AnalysisSpec(path, loops, delay, cost, losses, check, realtime)


OP_KEYS = ("at", "set", "states")


def _read_operating_point(node, ck: _Checker, where: str, loc) -> dict | None:
    """``operating_point``: "initial", "steady_state", a time t >= 0 [s], a list of times (one
    analysis per instant of the trajectory), or {at: one of those, set: {overrides for the
    linearisation only}, states: {block: [state values]}}."""
    out = {"at": "initial", "set": {}, "states": None}
    if isinstance(node, dict):
        node = ck.mapping(node, OP_KEYS, f"{where} 'operating_point'", loc)
        out["set"] = ck.overrides(node, "set", f"{where} 'operating_point'", loc)
        st = node.get("states")
        if st is not None:
            if not isinstance(st, dict) or not all(isinstance(v, (list, int, float)) for v in st.values()):
                ck.problems.append(Problem(_loc(st, loc), f"{where}: operating_point 'states' must map a block "
                                                          f"to its state values"))
                return None
            out["states"] = to_plain(st)
        at = node.get("at", "initial")
    else:
        at = node
    at = to_plain(at)

    def ok(a):
        return a in ("initial", "steady_state") or (isinstance(a, (int, float)) and not isinstance(a, bool)
                                                    and math.isfinite(a) and a >= 0)
    if isinstance(at, list) and at and all(ok(a) and not isinstance(a, str) for a in at):
        out["at"] = [float(a) for a in at]
    elif ok(at) and not isinstance(at, list):
        out["at"] = at if isinstance(at, str) else float(at)
    else:
        ck.problems.append(Problem(_loc(node, loc), f"{where}: 'operating_point' must be initial, steady_state, a "
                                                    f"time >= 0 [s], a list of times, or a mapping with 'at', 'set', "
                                                    f"'states'; got {at!r}"))
        return None
    return out


def _check_loop(path: str, lp: LoopSpec, ck: _Checker, where: str) -> bool:
    """Can the loop be analysed? The break element and the loop through it are found; at an
    initial operating point the loop is linearised (every block differentiable there), at a
    later one the blocks must have CasADi equations (the point itself needs a run). Problems
    are added to ``ck``, located at the loop or at the block."""
    from ..analysis.linearize import find_break, linearize_loop, operating_point, loop_blocks
    from ..build import build_system
    from ..compiler import make_layout
    from ..diagram.reader import load_diagram

    ov = {**lp.set, **lp.op_set}
    n0 = len(ck.problems)
    try:
        if lp.at == "initial":
            system, lay, op = operating_point(path, ov, "initial", lp.states, lp.loc)
            lp.linear = linearize_loop(system, lay, op, lp.break_at, lp.loc, path, ov)
            system = lp.linear.system
            names = list(lp.linear.blocks)
            lp.Ts = lp.linear.Ts
        else:
            system = build_system(load_diagram(path, ov))
            make_layout(system)
            element, brk, src, Ts, is_delay = find_break(system, lp.break_at, lp.loc)
            consumers = {db for (db, _), s_ in system.source.items() if s_ == brk}
            names = loop_blocks(system, consumers, src[0] if src else element, element if is_delay else None)
            if not names:
                raise DiagramError(Problem(lp.loc, f"analysis loop: no feedback loop through '{element}'"))
            bad = [n for n in names if not system.blocks[n].SYMBOLIC]
            if bad:
                raise DiagramError([Problem(system.diagram.block(n).loc, f"block type '{system.blocks[n].TYPE}' has no "
                                            f"CasADi equations (plain Python): the loop through it cannot be "
                                            f"linearised", n) for n in bad])
            lp.Ts = Ts
    except DiagramError as exc:
        for p in exc.problems:
            msg = p.message if p.message.startswith("analysis loop") else f"{where} '{lp.name}': {p.message}"
            ck.problems.append(Problem(p.location or lp.loc, msg, p.block))
        return False
    if lp.controller is not None and lp.controller not in names:
        ck.problems.append(Problem(lp.loc, f"{where}: block '{lp.controller}' is not on the loop (its blocks: "
                                           f"{', '.join(names)})"))
    return len(ck.problems) == n0


def _read_realtime(sec, ck: _Checker, top) -> dict | None:
    """The ``realtime`` option: None when off, else the settings (defaults filled in)."""
    out = {"examples": True, "blocks": True, "timing": True, "jit": None, "repeat": 200, "batch": 50,
           "operating_point": 0.0}
    if "realtime" not in sec:
        return out
    node = sec["realtime"]
    where = "analysis 'realtime'"
    if isinstance(node, bool):
        return out if node else None
    node = ck.mapping(node, REALTIME_KEYS, where, top)
    for k in ("examples", "blocks", "timing"):
        if k in node:
            if not isinstance(node[k], bool):
                ck.problems.append(Problem(_loc(node, top), f"{where}: '{k}' must be true or false, got {node[k]!r}"))
            else:
                out[k] = node[k]
    if "jit" in node:
        if node["jit"] not in ("auto", "on", "off"):
            ck.problems.append(Problem(_loc(node, top), f"{where}: 'jit' must be auto, on or off, got {node['jit']!r}"))
        else:
            out["jit"] = str(node["jit"])
    if "operating_point" in node:
        v = node["operating_point"]
        if v is not None and (isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v < 0):
            ck.problems.append(Problem(_loc(node, top), f"{where}: 'operating_point' must be a time >= 0 [s] or "
                                                        f"null, got {v!r}"))
        else:
            out["operating_point"] = None if v is None else float(v)
    for k in ("repeat", "batch"):
        if k in node:
            v = node[k]
            if isinstance(v, bool) or not isinstance(v, int) or v < 1:
                ck.problems.append(Problem(_loc(node, top), f"{where}: '{k}' must be an integer >= 1, got {v!r}"))
            else:
                out[k] = int(v)
    return out


def _check_delays(spec, ck: _Checker, loc):
    if spec is None:
        return
    if isinstance(spec, list):
        if not spec or not all(isinstance(x, (int, float)) and not isinstance(x, bool) and x >= 0 for x in spec):
            ck.problems.append(Problem(loc, "analysis 'cost.delays' must be a list of delays >= 0 [s]"))
        return
    if isinstance(spec, dict):
        if set(spec) <= {"up_to_margin", "points"} and "up_to_margin" in spec:
            ok = isinstance(spec["up_to_margin"], (int, float)) and spec["up_to_margin"] > 0 and \
                isinstance(spec.get("points", 11), int) and spec.get("points", 11) >= 2
        elif set(spec) == {"from", "to", "step"}:
            ok = (all(isinstance(spec[k], (int, float)) for k in spec) and spec["step"] > 0
                  and spec["to"] >= spec["from"] >= 0)
        else:
            ok = False
        if ok:
            return
    ck.problems.append(Problem(loc, "analysis 'cost.delays': a list [s], {up_to_margin: f, points: n} or "
                                    "{from: a, to: b, step: h}"))


def delay_grid(spec, margin: float, Ts: float, extra: Sequence[float] = ()) -> list[float]:
    """The delays [s] of a cost sweep: ``spec`` as in the section, ``margin`` the loop's exact
    sampled-data margin (used by ``up_to_margin``), plus ``extra`` delays (observations)."""
    if spec is None:
        spec = {"up_to_margin": 1.25, "points": 11}
    if isinstance(spec, list):
        xs = [float(x) for x in spec]
    elif "up_to_margin" in spec:
        top = spec["up_to_margin"] * (margin if math.isfinite(margin) else 2 * Ts)
        xs = np.linspace(0.0, top, int(spec.get("points", 11))).tolist()
    else:
        n = math.floor((spec["to"] - spec["from"]) / spec["step"] + 1e-9)
        xs = [spec["from"] + i * spec["step"] for i in range(n + 1)]
    xs += [float(x) for x in extra]
    out = []
    for x in sorted(xs):
        if not out or abs(x - out[-1]) > 1e-12:
            out.append(x)
    return out


def delay_overrides(xi: float, delay: Mapping) -> dict:
    """Overrides that give a delay ``xi`` [s]: the whole samples to ``delay['samples']`` (a
    ``delay`` block's n) and the rest to ``delay['fraction']`` (a computing_delay block's delay).
    Without a samples block, xi must stay below Ts (a computing delay >= Ts is a lost output)."""
    Ts = float(delay["Ts"])
    n = math.floor(xi / Ts + 1e-9)
    frac = xi - n * Ts
    if frac < 1e-12 * Ts:
        frac = 0.0
    if "samples" not in delay:
        if n > 0:
            raise DiagramError(Problem(None, f"delay {xi:g} s >= Ts = {Ts:g} s needs 'samples' in the analysis "
                                             f"'delay' mapping (a computing delay >= Ts is a lost output)"))
        return {delay["fraction"]: frac}
    return {delay["samples"]: n, delay["fraction"]: frac}


# --------------------------------------------------------------------------- growth


def estimate_growth(t: np.ndarray, e: np.ndarray, Ts: float, window: float,
                    floor_rel: float = 1e-9, cap_rel: float = 100.0) -> dict:
    """Per-sample growth factor of an error signal's envelope (a simulation's spectral radius).

    ``e`` (n_ticks x m) on the tick grid ``t``; the envelope is max |e| over consecutive
    windows of ``window`` seconds; ``log`` of the envelope is fitted by a straight line over
    the windows after the first, up to the first that leaves [floor_rel, cap_rel] times the
    first window's value (the linear range). Returns ``rho`` (None with fewer than three such
    windows), ``windows`` (how many were fitted), ``first`` and ``last`` envelope values.
    """
    t = np.asarray(t, float)
    a = np.max(np.abs(np.asarray(e, float).reshape(t.size, -1)), axis=1) if t.size else np.zeros(0)
    h = float(t[1] - t[0]) if t.size > 1 else Ts
    W = max(1, round(window / h))
    n = a.size // W
    if n == 0:
        return {"rho": None, "windows": 0, "first": float("nan"), "last": float("nan")}
    env = a[:n * W].reshape(n, W).max(axis=1)
    first = float(env[0])
    ref = first if first > 0 else float(env.max()) or 1.0
    use = []
    for i in range(1, n):
        if not (np.isfinite(env[i]) and floor_rel * ref < env[i] < cap_rel * ref):
            break
        use.append(i)
    rho = None
    if len(use) >= 3:
        idx = np.array(use, float)
        slope = np.polyfit(idx, np.log(env[use]), 1)[0]
        rho = float(math.exp(slope * Ts / (W * h)))
    finite = env[np.isfinite(env)]
    last = float(finite[-1]) if finite.size else float("nan")
    return {"rho": rho, "windows": len(use), "first": first, "last": last}


def growth_probe(results, status: str, *, signal: str, reference: str, Ts: float, window: float) -> dict:
    """Sweep probe: :func:`estimate_growth` of ``signal - reference`` of a run (also diverged)."""
    e = results[signal] - results[reference]
    g = estimate_growth(results.t, e, Ts, window)
    return {"rho_sim": g["rho"], "fit_windows": g["windows"], "env_first": g["first"], "env_last": g["last"]}


def sim_verdict(row: Mapping) -> bool | None:
    """Stable (True) / unstable (False) from a cross-check row, None when undecidable."""
    if row.get("status") == "error":
        return None
    rho = row.get("rho_sim")
    if rho is not None and not (isinstance(rho, float) and math.isnan(rho)):
        return bool(rho < 1.0)
    if row.get("status") == "diverged":
        return False
    first, last = row.get("env_first"), row.get("env_last")
    if first is None or last is None or not (np.isfinite(first) and np.isfinite(last)):
        return None
    return bool(last < first)


# --------------------------------------------------------------------------- margins


def loop_margins(loop: LoopSpec, path: str | None = None) -> dict:
    """Every margin of a loop (AnalysisFigure values, keys of
    :func:`~..analysis.loop_margins.loop_figures`), from the diagram's linearised loop."""
    from ..analysis.loop_margins import loop_figures

    lin = loop.linearize(path or "")
    return loop_figures(lin, alpha=loop.alpha)


def check_analysis(path: str | Path, system=None) -> list[Problem]:
    """Every problem of the diagram's ``analysis:`` section (none: an empty list), including
    loops that cannot be linearised at their operating point; ``system`` is not needed (each
    loop builds the diagram with its own overrides)."""
    try:
        read_analysis(path)
    except DiagramError as exc:
        return list(exc.problems)
    return []


# --------------------------------------------------------------------------- document


_STYLE = ("<style>body{font-family:sans-serif;max-width:1100px;margin:2em auto;line-height:1.4}"
          "table{border-collapse:collapse;margin:1em 0}td,th{border:1px solid #bbb;padding:3px 8px;"
          "text-align:left;vertical-align:top}th{background:#eee}img{max-width:100%}"
          "figcaption{font-style:italic}pre{background:#f6f6f6;padding:8px}</style>")


class _Doc:
    """A small document model rendered to Markdown and to HTML."""

    def __init__(self, title: str):
        self.title = title
        self.items: list[tuple] = []

    def h(self, text, level=2):
        self.items.append(("h", level, text))

    def p(self, text):
        self.items.append(("p", text))

    def table(self, header, rows):
        self.items.append(("table", list(header), [list(map(str, r)) for r in rows]))

    def img(self, name, caption):
        self.items.append(("img", name, caption))

    def pre(self, text):
        self.items.append(("pre", text))

    def markdown(self) -> str:
        out = [f"# {self.title}", ""]
        for it in self.items:
            if it[0] == "h":
                out += ["#" * it[1] + " " + it[2], ""]
            elif it[0] == "p":
                out += [it[1], ""]
            elif it[0] == "table":
                esc = lambda s: s.replace("|", "\\|")
                out.append("| " + " | ".join(esc(c) for c in it[1]) + " |")
                out.append("|" + "|".join("---" for _ in it[1]) + "|")
                out += ["| " + " | ".join(esc(c) for c in r) + " |" for r in it[2]]
                out.append("")
            elif it[0] == "img":
                out += [f"![{it[2]}]({it[1]})", "", f"*{it[2]}*", ""]
            elif it[0] == "pre":
                out += ["```", it[1], "```", ""]
        return "\n".join(out).rstrip() + "\n"

    def html(self) -> str:
        e = html.escape
        out = ["<!DOCTYPE html>", "<html><head><meta charset=\"utf-8\">", f"<title>{e(self.title)}</title>",
               _STYLE,
               "</head><body>", f"<h1>{e(self.title)}</h1>"]
        for it in self.items:
            if it[0] == "h":
                out.append(f"<h{it[1]}>{e(it[2])}</h{it[1]}>")
            elif it[0] == "p":
                out.append(f"<p>{e(it[1])}</p>")
            elif it[0] == "table":
                out.append("<table><tr>" + "".join(f"<th>{e(c)}</th>" for c in it[1]) + "</tr>")
                out += ["<tr>" + "".join(f"<td>{e(c)}</td>" for c in r) + "</tr>" for r in it[2]]
                out.append("</table>")
            elif it[0] == "img":
                out.append(f"<figure><img src=\"{e(it[1])}\" alt=\"{e(it[2])}\"><figcaption>{e(it[2])}"
                           f"</figcaption></figure>")
            elif it[0] == "pre":
                out.append(f"<pre>{e(it[1])}</pre>")
        out.append("</body></html>")
        return "\n".join(out) + "\n"


def _ms(x: float | None) -> str:
    if x is None:
        return "—"
    if math.isinf(x):
        return "none found"
    return f"{x * 1e3:.4g} ms"


def _g(x, digits=4) -> str:
    if x is None or (isinstance(x, float) and math.isnan(x)):
        return "—"
    return f"{x:.{digits}g}"


# --------------------------------------------------------------------------- the report


@dataclass
class CheckResult:
    """One cross-check simulation: the loop, the delay, what analysis and simulation say."""

    loop: str
    kind: str          # "below margin", "above margin", "observation"
    delay: float
    rho_analysis: float
    predicted_stable: bool
    rho_sim: float | None
    sim_stable: bool | None
    status: str
    seed_stable: bool | None = None
    source: str = ""

    @property
    def agree(self) -> bool:
        return self.sim_stable is not None and self.sim_stable == self.predicted_stable


@dataclass
class Report:
    """What :func:`report` computed and where it wrote it."""

    diagram: str
    folder: Path
    files: dict
    margins: dict                 # loop name -> {key: AnalysisFigure}
    checks: list                  # CheckResult
    cost: list                    # rows of the cost sweep (loop, variant, delay, J, status)
    losses: list                  # rows of the loss table
    seconds: float = 0.0
    realtime: dict = field(default_factory=dict)   # the real-time section's figures (empty when off)
    models: dict = field(default_factory=dict)     # loop name -> the analysed model, one line

    def summary_lines(self) -> list[str]:
        """The console summary: per loop the analysed model and its margins."""
        out = []
        for name, figs in self.margins.items():
            out.append(f"{name}:")
            out.append(f"  model: {self.models.get(name, '')}")
            for key in FIGURE_ORDER:
                if key in figs:
                    out.append(f"  {figs[key].describe()}")
        return out

    @property
    def agree(self) -> bool | None:
        """True when every cross-check agrees, None when there was none."""
        return None if not self.checks else all(c.agree for c in self.checks)


def report(diagram: str | Path, out_dir: str | Path | None = None, *, executor=None,
           workers: int | None = None, jit: str = "auto",
           progress: Callable[[str], None] | None = None) -> Report:
    """Analyse ``diagram`` as its ``analysis:`` section asks and write the report folder
    (default ``results/<name>/report``, named by the diagram's ``name:``). Simulations run through :func:`~.sweep.sweep` on
    ``executor`` (default: local processes, ``workers`` of them). Returns a :class:`Report`."""
    from ..results import default_folder
    from ..sweep.sweep import make_executor

    t0 = time.perf_counter()
    path = str(diagram)
    spec = read_analysis(path)
    from ..diagram.reader import load_diagram
    d = load_diagram(path)
    folder = Path(out_dir) if out_dir else default_folder(d.name, path) / "report"
    folder.mkdir(parents=True, exist_ok=True)
    say = progress or (lambda msg: None)
    doc = _Doc(f"Delay and loss report: {d.name}")
    doc.p(f"Diagram: {path}. Generated by coordsim on {time.strftime('%Y-%m-%d %H:%M:%S')}.")
    if d.description:
        doc.p(d.description.strip())
    files: dict[str, Path] = {}

    say("margins")
    margins, models = {}, {}
    for lp in spec.loops:
        say(f"linearising {lp.name}")
        margins[lp.name] = loop_margins(lp, path)
        models[lp.name] = lp.linear.describe()
        say(f"{lp.name}: {models[lp.name]}")
    if spec.loops:
        files["models"] = _write_models(spec, folder / "models.json")
        _margins_section(doc, spec, margins)
        say("poles versus delay")
        files["poles"] = _poles_plot(spec, margins, folder / "poles.png")
        doc.h("Poles versus delay")
        doc.p("Left: the rightmost closed-loop poles of the continuous loop L(s) e^{-s xi} (exact roots of "
              "the quasi-polynomial; SISO or decoupled loops, the critical channel), with the seed's "
              "first-order model Eq. 8.16 where it applies, for xi from 0 to 1.3 times the continuous "
              "margin. Middle: eigenvalues of the exact sampled-data closed loop (ZOH, fractional delay; "
              "per sample of the break element) in the z-plane. Right: their spectral radius versus xi; "
              "the loop is stable below 1.")
        doc.img("poles.png", "Poles versus computing delay xi (colour: xi)")

    realtime = {}
    if spec.realtime is not None:
        say("real-time requirements")
        realtime = _realtime_section(doc, spec, margins, folder, files, jit, say)

    ex = executor
    own = False
    needs_sim = spec.cost or spec.losses or spec.cross_check
    if needs_sim and ex is None:
        ex, own = make_executor(None, workers), True
    cost_rows, loss_rows, checks = [], [], []
    try:
        if spec.cost:
            say("cost versus delay")
            cost_rows = _cost_section(doc, spec, margins, ex, jit, folder, files, say)
        if spec.losses:
            say("loss table")
            loss_rows = _loss_section(doc, spec, ex, jit, folder, files)
        if spec.cross_check:
            say("cross-check")
            checks = _check_section(doc, spec, margins, ex, jit, folder, files)
    finally:
        if own:
            ex.close()
    seconds = time.perf_counter() - t0
    doc.p(f"Report computed in {seconds:.1f} s.")
    files["markdown"] = folder / "report.md"
    files["html"] = folder / "report.html"
    files["markdown"].write_text(doc.markdown())
    files["html"].write_text(doc.html())
    return Report(path, folder, files, margins, checks, cost_rows, loss_rows, seconds, realtime, models)


FIGURE_ORDER = ("sampled", "continuous", "pade2", "gain_margin", "phase_margin", "first_order",
                "displacement", "displacement_literal", "displacement_exact")
FIGURE_LABELS = {"sampled": "exact sampled-data delay margin", "continuous": "continuous delay margin",
                 "pade2": "Padé(2) margin", "gain_margin": "gain margin (no delay)",
                 "phase_margin": "phase margin (no delay)", "first_order": "Eq. 8.17 first-order bound",
                 "displacement": "Eq. 8.21 pole-displacement bound, corrected",
                 "displacement_literal": "Eq. 8.21 as printed", "displacement_exact": "exact pole-displacement bound"}


def _fig_value(f) -> str:
    if f.unit == "s":
        return _ms(f.value) + (f" ({f.detail['note']})" if f.value == 0 and f.detail.get("note") else "")
    if f.unit == "deg":
        return "none" if math.isinf(f.value) else f"{f.value:.4g}°"
    if math.isinf(f.value):
        return "inf"
    return f"{f.value:.4g} ({20 * math.log10(f.value):.3g} dB)" if f.value > 0 else f"{f.value:.4g}"


def _margins_section(doc: _Doc, spec: AnalysisSpec, margins: dict) -> None:
    doc.h("Delay margins")
    doc.p("Each loop is linearised from the diagram's own equations (CasADi Jacobians of every block on the loop "
          "at the operating point) and broken at the named element, whose delay xi is the analysed variable: "
          "the element's consumers see its input sampled at Ts, zero-order held and delayed by xi. Each figure "
          "says whether it is an approximation or exact, and whether it treats the loop as continuous or as "
          "sampled (exact ZOH of the continuous part over the base tick, the delayed signal switching inside "
          "the tick). The seed's bounds (Eq. 8.17, 8.21) appear only where their assumption holds: the "
          "linearised continuous loop is a set of decoupled double integrators under PD.")
    loops = spec.loops
    doc.h("Analysed models", 3)
    for lp in loops:
        lin = lp.linear
        doc.p(f"{lp.name}: {lin.describe()}." + (" " + " ".join(lin.notes) if lin.notes else ""))
        resid = max((b.residual() for b in lin.blocks.values()), default=0.0)
        doc.p(f"{lp.name}: {len(lin.blocks)} blocks on the loop, {lin.n_state} states in the sampled-data model "
              f"(base tick {lin.h * 1e3:g} ms, period {lin.P} tick(s)); equilibrium residual at the operating "
              f"point (largest |dx/dt| or |z(k+1) - z(k)| of a loop block): {resid:.3g}"
              + ("" if resid < 1e-9 else " (not an equilibrium: the linearisation is frozen at this instant)") + ".")
        fixed = lin.fixed_modes() ** (lin.NE / lin.P)
        fixed = fixed[np.abs(fixed) > 1e-9]
        if fixed.size:
            big = fixed[np.abs(fixed) >= 1 - 1e-6]
            doc.p(f"{lp.name}: {fixed.size} mode(s) the loop cannot move (uncontrollable from the break or "
                  f"unobservable at it; the same for every delay, left out of the margins): |z| = "
                  + ", ".join(f"{abs(z):.6g}" for z in sorted(fixed, key=abs, reverse=True)[:8])
                  + (f". {big.size} of them on or outside the unit circle: the diagram is not asymptotically "
                     f"stable at this point whatever the delay" if big.size else "") + ".")
    header = ["figure", "what it is"] + [lp.name for lp in loops]
    rows = [["break point", "element, its sample time"] + [f"{lp.linear.break_at[0]}, {_ms(lp.Ts)}" for lp in loops]]
    sm = [getattr(lp.linear, "seed_model", {}) for lp in loops]
    if any(m.get("holds") for m in sm):
        rows.append(["Kp, KD [1/s^2, 1/s]", "of the linearised loop (seed model)"]
                    + [", ".join(f"{a:.6g}/{b:.6g}" for a, b in zip(m["kp"], m["kd"])) if m.get("holds") else "—"
                       for m in sm])
    for key in FIGURE_ORDER:
        have = [margins[lp.name].get(key) for lp in loops]
        f0 = next((f for f in have if f is not None), None)
        if f0 is None:
            continue
        label = FIGURE_LABELS[key]
        vals = []
        for lp, f in zip(loops, have):
            v = "—" if f is None else _fig_value(f)
            if f is not None and key.startswith("displacement") and lp.alpha is not None:
                v += f" (alpha {lp.alpha:g})"
            vals.append(v)
        rows.append([label, f0.kind + (f" ({f0.source})" if f0.source else "")] + vals)
        if key == "sampled":
            rows.append(["sampled-data margin / Ts", "exact, sampled-data"]
                        + [_g(margins[lp.name]["sampled"].value / lp.Ts) for lp in loops])
        if key == "first_order" and any(lp.seed_bound is not None for lp in loops):
            rows.append(["seed's printed bound (Table 8.1)", "reference, not computed"]
                        + [_ms(lp.seed_bound) for lp in loops])
    doc.table(header, rows)
    notes = []
    for lp, m in zip(loops, sm):
        s = margins[lp.name]["sampled"]
        if math.isfinite(s.value) and s.value > 0:
            z = complex(s.detail["critical_eigenvalue"])
            notes.append(f"{lp.name}: the sampled-data loop loses stability at xi = {_ms(s.value)} "
                         f"({s.value / lp.Ts:.3g} Ts) with its critical eigenvalue at {abs(z):.4f} "
                         f"∠{math.degrees(math.atan2(z.imag, z.real)):.1f}°, "
                         f"{s.detail['critical_frequency'] / (2 * math.pi):.3g} Hz.")
        if not m.get("holds"):
            notes.append(f"{lp.name}: Eq. 8.17/8.21 not shown: {m.get('why', '')}.")
    if notes:
        doc.p(" ".join(notes))
    methods = {}
    for lp in loops:
        for key in FIGURE_ORDER:
            f = margins[lp.name].get(key)
            if f is not None:
                methods.setdefault(FIGURE_LABELS[key], f.method)
    doc.p("Methods: " + "; ".join(f"{label}: {m}" for label, m in methods.items()) + ".")


def _write_models(spec: AnalysisSpec, path: Path) -> Path:
    """The analysed models as JSON: per loop its description, break point, operating point, the
    Jacobians of every block on it and the discrete open loop G (v -> u_c, dt) without delay."""
    import json

    out = {}
    for lp in spec.loops:
        lin = lp.linear
        G = lin.discrete_open_loop()
        out[lp.name] = {
            "model": lin.describe(), "break_at": ".".join(lin.break_at), "samples": ".".join(lin.source),
            "Ts": lin.Ts, "base_tick": lin.h, "period_ticks": lin.P, "operating_time": lin.op.t,
            "overrides": to_plain(lin.overrides), "notes": list(lin.notes),
            "blocks": {n: {"type": b.type, "kind": b.kind, "Ts": b.Ts, "A": b.A.tolist(), "B": b.B.tolist(),
                           "C": b.C.tolist(), "D": b.D.tolist(), "inputs": [list(p) for p in b.inputs],
                           "outputs": [list(p) for p in b.outputs]} for n, b in lin.blocks.items()},
            "discrete_open_loop_G": {"A": np.asarray(G.A).tolist(), "B": np.asarray(G.B).tolist(),
                                     "C": np.asarray(G.C).tolist(), "D": np.asarray(G.D).tolist(), "dt": G.dt,
                                     "note": "from the element's output v to its input u_c; the loop is -G in "
                                             "negative feedback"},
        }
    path.write_text(json.dumps(out, indent=1))
    return path


def _seed_channel(lp, figs):
    """(kp, kd) of the critical channel when the seed's model holds, else None."""
    m = getattr(lp.linear, "seed_model", {})
    if not m.get("holds"):
        return None
    i = int(figs["continuous"].detail.get("critical_channel", 0))
    return float(m["kp"][i]), float(m["kd"][i])


def _poles_plot(spec: AnalysisSpec, margins: dict, path: Path) -> Path:
    import control
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ..analysis.computing_delay import continuous_poles
    from ..analysis.loop_margins import tf_coeffs

    loops = spec.loops
    fig, axes = plt.subplots(len(loops), 3, figsize=(13, 3.6 * len(loops)), squeeze=False)
    cmap = plt.get_cmap("viridis")
    for r, lp in enumerate(loops):
        figs = margins[lp.name]
        lin = lp.linear
        cont = figs["continuous"].value
        samp = figs["sampled"].value
        top = 1.3 * max(v for v in (cont, samp, lp.Ts) if math.isfinite(v))
        ax = axes[r, 0]
        ct = _seed_channel(lp, figs)
        L0 = None
        if ct is not None:
            L0 = control.tf([ct[1], ct[0]], [1.0, 0.0, 0.0])
        else:
            Gc, _ = lin.continuous_open_loop()
            if Gc is not None and Gc.ninputs == 1:
                L0 = tf_coeffs(-Gc)
        if L0 is not None and math.isfinite(cont) and cont > 0:
            xis = np.linspace(0.0, top, 41)  # the z-plane's delays: one colour scale per row
            poles = continuous_poles(L0, xis, order=12, refine=True, count=4)
            for i, xi in enumerate(xis):
                c = cmap(i / (len(xis) - 1))
                ax.plot(poles[i].real, poles[i].imag, ".", color=c, ms=3)
                if ct is not None:
                    kp, kd = ct
                    a, b, cc = 1 - kd * xi, kd - kp * xi, kp
                    if abs(a) > 1e-12:
                        taylor = np.roots([a, b, cc])
                        ax.plot(taylor.real, taylor.imag, "x", color=c, ms=3, alpha=0.5)
            ax.axvline(0, color="k", lw=0.8)
            design = poles[0][np.isfinite(poles[0])]          # the closed-loop poles without delay
            if design.size:
                span = float(np.max(np.abs(design)))
                span = span if span > 0 else 1.0
                ax.set_xlim(-1.6 * span, 1.0 * span)
                ax.set_ylim(-2.5 * span, 2.5 * span)
            ax.set_title(f"{lp.name}: s-plane (dots exact" + (", x Eq. 8.16)" if ct else ")"), fontsize=9)
        else:
            ax.text(0.5, 0.5, "MIMO loop (coupled): see the z-plane", ha="center", va="center", transform=ax.transAxes)
        ax.set_xlabel("Re s [1/s]")
        ax.set_ylabel("Im s [rad/s]")
        xs = np.linspace(0.0, top, 91)
        ax = axes[r, 1]
        th = np.linspace(0, 2 * np.pi, 200)
        ax.plot(np.cos(th), np.sin(th), "k", lw=0.8)
        rho = []
        for i, xi in enumerate(xs):
            z = lin.poles(xi)
            rho.append(float(np.max(np.abs(z))) if z.size else 0.0)
            ax.plot(z.real, z.imag, ".", color=cmap(i / (len(xs) - 1)), ms=2)
        ax.set_aspect("equal")
        ax.set_title(f"{lp.name}: z-plane, sampled-data (Ts = {lp.Ts * 1e3:g} ms)", fontsize=9)
        shade = f"colour: xi from 0 (dark) to {top * 1e3:.3g} ms (light)"
        ax.set_xlabel(f"Re z; {shade}")
        ax.set_ylabel("Im z")
        if axes[r, 0].lines:  # the s-plane drawn (not a MIMO loop)
            axes[r, 0].set_xlabel(f"Re s [1/s]; {shade}")
        ax = axes[r, 2]
        ax.plot(xs * 1e3, rho, "C0")
        ax.axhline(1.0, color="k", lw=0.8)
        lines = [(cont, "continuous", "C2"), (samp, "exact sampled-data", "C3")]
        if "first_order" in figs:
            lines.insert(0, (figs["first_order"].value, "Eq. 8.17", "C1"))
        for val, lab, col in lines:
            if math.isfinite(val) and val <= xs[-1]:
                ax.axvline(val * 1e3, color=col, ls="--", lw=1, label=f"{lab} {val * 1e3:.3g} ms")
        ax.set_xlabel("xi [ms]")
        ax.set_ylabel("spectral radius")
        ax.legend(fontsize=7)
        ax.set_title(f"{lp.name}: sampled-data spectral radius", fontsize=9)
        ax.grid(alpha=0.3)
    fig.tight_layout()
    plotstyle.save(fig, path)
    plt.close(fig)
    return path


def _num(v) -> float:
    return float("nan") if v is None else float(v)


def _mean_metric(rows, metric):
    vals = [r.get(metric) for r in rows]
    if any(r["status"] != "ok" for r in rows) or any(v is None for v in vals):
        return float("nan")
    return float(np.mean(vals))


def _cost_section(doc, spec, margins, ex, jit, folder, files, say) -> list:
    from ..sweep.sweep import sweep

    c = spec.cost
    points, tags = [], []
    for lp in spec.loops:
        m = margins[lp.name]["sampled"].value
        xs = delay_grid(c["delays"], m, lp.Ts, [o.delay for o in lp.observations])
        if "samples" not in spec.delay:
            xs = [x for x in xs if x < spec.delay["Ts"] * (1 - 1e-9)]
        for v in c["variants"]:
            for xi in xs:
                points.append({**lp.set, **v.set, **delay_overrides(xi, spec.delay)})
                tags.append((lp.name, v.label, xi))
    total = len(points) * len(c["seeds"] or [1])
    def tick(done, n, row):
        if done % 10 == 0 or done == n:
            say(f"cost versus delay: {done}/{n}")

    res = sweep(spec.path, points, seeds=c["seeds"], executor=ex, jit=jit, progress=tick)
    res.write_csv(folder / "cost_sweep.csv")
    files["cost_csv"] = folder / "cost_sweep.csv"
    metric = c["metric"]
    by_index: dict[int, list] = {}
    for r in res.rows:
        by_index.setdefault(r["index"], []).append(r)
    rows = []
    for i, (loop, label, xi) in enumerate(tags):
        rs = by_index.get(i, [])
        status = ",".join(sorted({r["status"] for r in rs})) or "missing"
        rows.append({"loop": loop, "variant": label, "delay": xi, "J": _mean_metric(rs, metric), "status": status,
                     "message": next((r["message"] for r in rs if r["message"]), "")})
    files["cost_plot"] = _cost_plot(spec, margins, rows, metric, folder / "cost_vs_delay.png")
    doc.h("Cost versus delay")
    doc.p(f"The cost {metric} (the diagram's metric; the seed's Eq. 8.24 form, mean over its window) from "
          f"{total} simulations of the diagram, one per loop, variant and delay (seed Figs. 8.2-8.7). "
          f"A run that diverged has no cost; it is marked at the top of its panel. Vertical lines: "
          f"the first-order bound Eq. 8.17 and the exact sampled-data margin.")
    doc.img("cost_vs_delay.png", f"{metric} versus computing delay")
    header = ["loop", "delay", "delay / Ts"] + [f"{metric}: {v.label}" for v in c["variants"]]
    table = []
    for lp in spec.loops:
        for xi in sorted({r["delay"] for r in rows if r["loop"] == lp.name}):
            line = [lp.name, _ms(xi), f"{xi / lp.Ts:.3g}"]
            for v in c["variants"]:
                hit = [r for r in rows if r["loop"] == lp.name and r["variant"] == v.label
                       and abs(r["delay"] - xi) < 1e-12]
                line.append("" if not hit else _g(hit[0]["J"]) if hit[0]["status"] == "ok" else hit[0]["status"])
            table.append(line)
    doc.table(header, table)
    errors = [r for r in rows if "error" in r["status"]]
    if errors:
        doc.p("Runs that failed: " + "; ".join(f"{r['loop']} {r['variant']} xi = {_ms(r['delay'])}: {r['message']}"
                                               for r in errors[:5]))
    return rows


def _cost_plot(spec, margins, rows, metric, path: Path) -> Path:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    loops = spec.loops
    fig, axes = plt.subplots(1, len(loops), figsize=(4.6 * len(loops), 3.8), squeeze=False)
    for k, lp in enumerate(loops):
        ax = axes[0, k]
        mine = [r for r in rows if r["loop"] == lp.name]
        finite = [r["J"] for r in mine if r["status"] == "ok" and np.isfinite(r["J"]) and r["J"] > 0]
        top = max(finite) * 10 if finite else 1.0
        for j, v in enumerate(spec.cost["variants"]):
            rs = sorted((r for r in mine if r["variant"] == v.label), key=lambda r: r["delay"])
            ok = [r for r in rs if r["status"] == "ok" and np.isfinite(r["J"]) and r["J"] > 0]
            bad = [r for r in rs if r not in ok]
            ax.semilogy([r["delay"] * 1e3 for r in ok], [r["J"] for r in ok], "o-", color=f"C{j}", ms=4, label=v.label)
            if bad:
                ax.semilogy([r["delay"] * 1e3 for r in bad], [top] * len(bad), "x", color=f"C{j}", ms=7,
                            label=f"{v.label}: diverged")
        for val, lab, col in ((margins[lp.name]["first_order"].value if "first_order" in margins[lp.name]
                               else math.nan, "Eq. 8.17", "C1"),
                              (margins[lp.name]["sampled"].value, "exact sampled-data margin", "C3")):
            if math.isfinite(val):
                ax.axvline(val * 1e3, color=col, ls="--", lw=1, label=f"{lab} {val * 1e3:.3g} ms")
        ax.set_xlabel("computing delay xi [ms]")
        ax.set_ylabel(metric)
        ax.set_title(lp.name, fontsize=9)
        ax.grid(alpha=0.3, which="both")
        ax.legend(fontsize=7)
    fig.tight_layout()
    plotstyle.save(fig, path)
    plt.close(fig)
    return path


def _loss_section(doc, spec, ex, jit, folder, files) -> list:
    from ..sweep.sweep import sweep

    L = spec.losses
    loop_set = next((lp.set for lp in spec.loops if lp.name == L["loop"]), {}) if L["loop"] else {}
    points, tags = [], []
    for ci, case in enumerate(L["cases"]):
        for vi, v in enumerate(L["variants"]):
            points.append({**loop_set, **v.set, **case.set})
            tags.append((ci, vi))
    res = sweep(spec.path, points, seeds=L["seeds"], executor=ex, jit=jit)
    res.write_csv(folder / "losses.csv")
    files["losses_csv"] = folder / "losses.csv"
    by_index: dict[int, list] = {}
    for r in res.rows:
        by_index.setdefault(r["index"], []).append(r)
    J = {}
    status = {}
    for i, tag in enumerate(tags):
        rs = by_index.get(i, [])
        J[tag] = _mean_metric(rs, L["metric"])
        status[tag] = ",".join(sorted({r["status"] for r in rs}))
    doc.h("Lost outputs")
    doc.p(f"The cost {L['metric']} with runs of lost outputs (a lost output is not updated: the previous "
          f"value is held), like the seed's Tables 8.2 and 8.4. Change: relative to the first row. "
          f"The seed's figures, where given, are references printed in the dissertation.")
    header = ["case"]
    for v in L["variants"]:
        header += [f"{v.label}", "change"]
        if any(c.seed for c in L["cases"]):
            header += ["seed", "seed change"]
    rows_out, table = [], []
    for ci, case in enumerate(L["cases"]):
        line = [case.label]
        for vi, v in enumerate(L["variants"]):
            ours = J[(ci, vi)]
            base = J[(0, vi)]
            ch = (ours / base - 1) * 100 if np.isfinite(ours) and np.isfinite(base) and base != 0 else float("nan")
            shown = _g(ours, 6) if status[(ci, vi)] == "ok" else status[(ci, vi)]
            line += [shown, "" if ci == 0 else f"{ch:+.3g} %"]
            seed_v = case.seed[vi] if case.seed else None
            if any(c.seed for c in L["cases"]):
                s0 = L["cases"][0].seed[vi] if L["cases"][0].seed else None
                sch = (seed_v / s0 - 1) * 100 if seed_v is not None and s0 else None
                line += [_g(seed_v, 6), "" if ci == 0 or sch is None else f"{sch:+.3g} %"]
            rows_out.append({"case": case.label, "variant": v.label, "J": ours, "change_percent": ch,
                             "seed": seed_v, "status": status[(ci, vi)]})
        table.append(line)
    doc.table(header, table)
    return rows_out


def _check_section(doc, spec, margins, ex, jit, folder, files) -> list:
    from ..sweep.sweep import sweep

    X = spec.cross_check
    checks: list[CheckResult] = []
    csv_rows = []
    skipped = []
    for lp in spec.loops:
        figs = margins[lp.name]
        m = figs["sampled"].value
        if not math.isfinite(m) or m <= 0:
            skipped.append(lp.name)
            continue
        wc = float(figs["sampled"].detail.get("critical_frequency", 0.0))
        window = X["window"] or max(5 * lp.Ts, (2 * math.pi / wc) if wc > 0 else 10 * lp.Ts)
        cases = [("below margin", X["below"] * m, None, ""), ("above margin", X["above"] * m, None, "")]
        cases += [("observation", o.delay, o.stable, o.source) for o in lp.observations]
        if "samples" not in spec.delay:
            cases = [c for c in cases if c[1] < spec.delay["Ts"] * (1 - 1e-9)]
        points = [{**lp.set, **X["set"], **delay_overrides(c[1], spec.delay)} for c in cases]
        probe = functools.partial(growth_probe, signal=X["signal"], reference=X["reference"], Ts=lp.Ts,
                                  window=window)
        res = sweep(spec.path, points, executor=ex, jit=jit, probe=probe)
        for r in res.rows:
            csv_rows.append({"loop": lp.name, **r})
        rows = {r["index"]: r for r in res.rows}
        for i, (kind, xi, seed_stable, source) in enumerate(cases):
            r = rows[i]
            rho_an = lp.linear.rho(xi)
            checks.append(CheckResult(lp.name, kind, xi, rho_an, bool(rho_an < 1.0), r.get("rho_sim"),
                                      sim_verdict(r), r["status"], seed_stable, source))
    _write_rows(folder / "cross_check.csv", csv_rows)
    files["cross_check_csv"] = folder / "cross_check.csv"
    doc.h("Cross-check: simulation against analysis")
    doc.p(f"The diagram is simulated with {_overrides_text(X['set'])} at delays {X['below']:g} and "
          f"{X['above']:g} times each loop's exact sampled-data margin, and at the delays of the seed's "
          f"observations. The simulated growth factor per sample is fitted to the envelope of "
          f"|{X['signal']} - {X['reference']}| in its linear range; the analysis gives the spectral radius "
          f"of the exact sampled-data model at the same delay. A loop is stable when the factor is below 1.")
    table = []
    for c in checks:
        table.append([c.loop, c.kind + (f" ({c.source})" if c.source else ""), _ms(c.delay),
                      f"{c.rho_analysis:.5f}", "stable" if c.predicted_stable else "unstable",
                      _g(c.rho_sim, 5) if c.rho_sim is not None else ("diverged" if c.status == "diverged" else "—"),
                      {True: "stable", False: "unstable", None: "undecided"}[c.sim_stable],
                      "" if c.seed_stable is None else ("stable" if c.seed_stable else "unstable"),
                      "yes" if c.agree else "NO"])
    doc.table(["loop", "check", "delay", "rho analysis", "analysis says", "rho simulation", "simulation says",
               "seed says", "agree"], table)
    n_ok = sum(c.agree for c in checks)
    seed_ok = [c for c in checks if c.seed_stable is not None]
    verdict = (f"Simulation and analysis agree on {n_ok} of {len(checks)} checks"
               + ("." if n_ok == len(checks) else ": they DISAGREE on " + "; ".join(
                   f"{c.loop} at {_ms(c.delay)}" for c in checks if not c.agree) + "."))
    if seed_ok:
        hits = sum(c.seed_stable == c.predicted_stable for c in seed_ok)
        verdict += (f" The exact sampled-data margins predict {hits} of {len(seed_ok)} of the seed's "
                    f"observations" + ("." if hits == len(seed_ok) else ", not: " + "; ".join(
                        f"{c.loop} at {_ms(c.delay)}" for c in seed_ok if c.seed_stable != c.predicted_stable) + "."))
    if skipped:
        verdict += " No finite margin, not checked: " + ", ".join(skipped) + "."
    doc.p(verdict)
    return checks


def _overrides_text(ov: Mapping) -> str:
    if not ov:
        return "no extra overrides"
    return "overrides " + ", ".join(f"{k} = {v}" for k, v in ov.items())


def _write_rows(path: Path, rows: list[dict]) -> None:
    import csv
    cols = list(dict.fromkeys(k for r in rows for k in r))
    with path.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(cols)
        for r in rows:
            w.writerow(["" if r.get(c) is None else r.get(c) for c in cols])


# --------------------------------------------------------------------------- real time (Sec. 8.2.3, 8.4, 8.5)


#: The seed's worked examples of Ch. 8: the inputs it states and the figures it prints.
#: The printed figures are references shown beside ours (never used to compute anything);
#: ours are computed from the inputs by the analysis library.
SEED_WORKED_EXAMPLES = {
    "fractional_delay": {
        "source": "Sec. 8.2.3, Eq. 8.6 and 8.7",
        "plant": "G(s) = e^{-1.5 s}/(1 + s)",
        "num": (1.0,), "den": (1.0, 1.0), "system_delay": 1.5, "Ts": 1.0,
        "cases": (
            {"equation": "Eq. 8.6", "xi": 0.6,
             "printed": {"gain": 0.5934, "zeros": (-0.0652,), "poles": (0.0, 0.0, 0.0, 0.3679)}},
            {"equation": "Eq. 8.7", "xi": 0.3,
             "printed": {"gain": 0.1813, "zeros": (-2.4872,), "poles": (0.0, 0.0, 0.3679)}},
        ),
    },
    "kbc_iterations": {
        "source": "Sec. 8.4, Eq. 8.23", "a0": -5.0, "b0": 5.0, "c0": 0.0, "K": 0.5, "delta": 0.001,
        "printed": 13,
    },
    "perceptron": {
        "source": "Sec. 8.5, Table 8.3", "N": 4, "N1": 15, "N2": 1, "vector_dim": 4,
        "printed": (451, 272, 16, 16),
    },
}


def is_coordinator(block) -> bool:
    """A block the report counts and times: it declares iterative searches
    (:meth:`~coordsim.engine.block.Block.search_iterations`) or a neural network
    (:meth:`~coordsim.engine.block.Block.network_structure`)."""
    return block.search_iterations() is not None or block.network_structure() is not None


def coordinator_types() -> list[str]:
    """The registered block types that declare searches or a network (sorted)."""
    from ..block import Block
    from ..plugins import block_types

    return sorted(t for t, cls in block_types().items()
                  if cls.search_iterations is not Block.search_iterations
                  or cls.network_structure is not Block.network_structure)


def pulse_transfer_function(model) -> dict:
    """Gain, zeros and poles of the SISO pulse transfer function of a
    :class:`~.delay_margins.FractionalDelayModel` (or a discrete StateSpace): G(z) =
    gain prod(z - zeros) / prod(z - poles), poles the eigenvalues of the augmented model,
    zeros the roots of its numerator. Values within 1e-9 of 0 are set to 0."""
    import scipy.signal as ssig

    sysd = getattr(model, "system", model)
    A, B, C, D = (np.asarray(M, dtype=float) for M in (sysd.A, sysd.B, sysd.C, sysd.D))
    num, den = ssig.ss2tf(A, B, C, D)
    num = np.atleast_1d(np.asarray(num, float)[0])
    scale = np.max(np.abs(num)) if num.size else 0.0
    nz = np.flatnonzero(np.abs(num) > 1e-12 * scale) if scale > 0 else np.zeros(0, int)
    num = num[nz[0]:] if nz.size else np.zeros(1)

    def clean(v):
        v = np.asarray(v, complex)
        v = np.where(np.abs(v.imag) < 1e-9 * np.maximum(1.0, np.abs(v)), v.real, v)
        v = np.where(np.abs(v) < 1e-9, 0.0, v)
        return sorted(v.tolist(), key=lambda c: (abs(c), complex(c).real))

    poles = clean(np.linalg.eigvals(A)) if A.size else []
    zeros = clean(np.roots(num)) if num.size > 1 else []
    return {"gain": float(num[0] / den[0]), "zeros": zeros, "poles": poles}


def _root_factor(r, digits: int) -> str:
    r = complex(r)
    if r == 0:
        return "z"
    if r.imag == 0:
        return f"(z {'-' if r.real > 0 else '+'} {abs(r.real):.{digits}f})"
    return f"(z - ({r.real:.{digits}f}{r.imag:+.{digits}f}j))"


def zpk_text(gain: float, zeros, poles, digits: int = 4) -> str:
    """``gain (z - z1)... / (z^m (z - p1)...)``, roots at the origin written as powers of z."""
    def side(roots):
        n0 = sum(1 for r in roots if complex(r) == 0)
        parts = ([f"z^{n0}" if n0 > 1 else "z"] if n0 else []) + [_root_factor(r, digits) for r in roots
                                                                   if complex(r) != 0]
        return " ".join(parts) if parts else "1"
    return f"{gain:.{digits}f} {side(zeros)} / ({side(poles)})"


def _roots_text(roots, digits: int = 4) -> str:
    if not roots:
        return "none"
    out = []
    for r in roots:
        r = complex(r)
        out.append(f"{r.real:.{digits}f}" if r.imag == 0 else f"{r.real:.{digits}f}{r.imag:+.{digits}f}j")
    return ", ".join("0" if s.strip("-0.") == "" else s for s in out)


def fractional_delay_examples() -> list[dict]:
    """The seed's Eq. 8.6/8.7 example computed with :func:`~.delay_margins.fractional_delay_c2d`:
    one dict per case with the inputs, the split of the total delay into m Ts + tau, ours
    (gain, zeros, poles) and the printed reference."""
    import control

    from ..analysis.delay_margins import fractional_delay_c2d

    ex = SEED_WORKED_EXAMPLES["fractional_delay"]
    plant = control.tf(list(ex["num"]), list(ex["den"]))
    out = []
    for case in ex["cases"]:
        total = ex["system_delay"] + case["xi"]
        model = fractional_delay_c2d(plant, ex["Ts"], delay=total)
        ours = pulse_transfer_function(model)
        out.append({"equation": case["equation"], "xi": case["xi"], "delay": total, "Ts": ex["Ts"],
                    "whole": model.whole, "frac": model.frac, "ours": ours, "printed": case["printed"],
                    "match": _matches(ours, case["printed"], 4)})
    return out


def _matches(ours: dict, printed: dict, digits: int) -> bool:
    """Ours rounded to ``digits`` decimals equal the printed values (the seed prints 4)."""
    def rnd(vals):
        return sorted(round(complex(v).real, digits) + 0.0 for v in vals)
    return (round(ours["gain"], digits) == round(printed["gain"], digits)
            and rnd(ours["zeros"]) == rnd(printed["zeros"]) and rnd(ours["poles"]) == rnd(printed["poles"]))


@dataclass(frozen=True)
class KbcIterations:
    """Eq. 8.23 figures of one KBC block (see :func:`kbc_block_iterations`)."""

    block: str
    type: str
    searches: tuple          # (label, a0, b0, c0, K, delta, seed form or None, general form, note)
    unrolled_per_search: int
    per_sample: int
    max_iter: int


def kbc_block_iterations(block) -> KbcIterations | None:
    """Worst-case search iterations of a block that runs iterative root searches (its
    :meth:`~coordsim.engine.block.Block.search_iterations`; None if it declares none):
    Eq. 8.23 as printed (K = 0.5 only) and the general form of
    :func:`~.analysis.kbc_worst_case_iterations` for each distinct search, and the block's own
    unrolled worst case per sample (its symbolic search runs exactly that many iterations)."""
    from ..analysis.computing_delay import kbc_worst_case_iterations

    spec = block.search_iterations()
    if spec is None:
        return None
    K, delta = spec["K"], spec["delta"]

    def figures(label, a0, b0, c0, note=""):
        seed = kbc_worst_case_iterations(a0, b0, delta, 0.5, form="seed") if K == 0.5 else None
        if seed is not None and abs(c0 - 0.5 * (a0 + b0)) > 1e-12 * (b0 - a0):
            note = (note + "; " if note else "") + "root off the middle: Eq. 8.23 assumes c0 = (a0 + b0)/2"
        if K != 0.5:
            note = (note + "; " if note else "") + "Eq. 8.23 holds for K = 0.5 only"
        gen = kbc_worst_case_iterations(a0, b0, delta, K, c0=c0, form="general")
        return (label, a0, b0, c0, K, delta, seed, gen, note)

    searches = tuple(figures(*search) for search in spec["searches"])
    return KbcIterations(block.name, block.TYPE, searches, spec["unrolled_per_search"], spec["per_sample"],
                         spec["max_iter"])


@dataclass(frozen=True)
class NetworkCount:
    """Table 8.3 figures of one neural network in a block (see :func:`nn_block_counts`)."""

    block: str
    type: str
    nodes: tuple             # (N, N1, N2) nodes
    sizes: tuple             # (input node sizes, hidden node size, output node size)
    coupling: str
    counts: tuple            # (label, what it is, OperationCount)


def nn_block_counts(block) -> NetworkCount | None:
    """Table 8.3 for the network of an NN block (or a kbc_multi's predictor network), None if
    it has none: nodes counted as scalar nodes (the table as printed); vector nodes of a common
    dimension d with uncoupled weights (d times that; exact for diagonal coupling, the seed's
    lower bound "at least d times" for full coupling); and the equivalent scalar network of a
    fully coupled vector-node network (exact for the table's algorithm)."""
    from ..analysis.computing_delay import perceptron_operation_count

    st = block.network_structure()
    if st is None:
        return None
    label, N, N1, N2, ins, m, q, coupling = st
    sizes = set(ins) | {m, q}
    scalar = sizes == {1}
    counts = [("nodes as scalar nodes (Table 8.3 as printed)",
               "exact" if scalar else "approximation: ignores the node sizes",
               perceptron_operation_count(N, N1, N2))]
    if not scalar and len(sizes) == 1:
        d = sizes.pop()
        counts.append((f"vector nodes of dimension {d}, uncoupled weights",
                       "exact (diagonal coupling)" if coupling == "diagonal" else
                       "lower bound for full coupling (Sec. 8.5: 'at least d times')",
                       perceptron_operation_count(N, N1, N2, vector_dim=d)))
    if not scalar and coupling == "full":
        counts.append((f"equivalent scalar network {sum(ins)}-{N1 * m}-{N2 * q} (full weight matrices)",
                       "exact count of the table's algorithm for this network",
                       perceptron_operation_count(sum(ins), N1 * m, N2 * q)))
    return NetworkCount(label, block.TYPE, (N, N1, N2), (ins, m, q), coupling, tuple(counts))


@dataclass(frozen=True)
class BlockTiming:
    """One measured execution-time figure of a coordinator block (see :func:`time_block`)."""

    block: str
    type: str
    path: str                # "native C" or "CasADi VM"
    how: str                 # what one sample is
    time: object             # analysis.ExecutionTime, seconds per step
    instructions: int
    build_seconds: float
    note: str = ""


def block_step_function(block):
    """One sample of a discrete symbolic block as a CasADi Function
    ``step(z, k, w, u) -> (z_next, y)``: outputs then update at t = k Ts (the engine's order);
    ``u`` all input ports stacked, ``y`` all output ports stacked."""
    import casadi as ca

    from .. import symbolic

    fns = symbolic.functions(block)  # the block's functions, shared with the build (built once)
    Ts = block.sample_time
    k = ca.SX.sym("k")
    z = ca.SX.sym("z", block.n_dstate)
    w = ca.SX.sym("w", block.n_noise)
    u = [ca.SX.sym(p.name, p.size) for p in block.input_ports()]
    args = [k * Ts, k, ca.SX(0, 1), z, w, *u]
    ys = fns.outputs.call(args)
    y = ca.vertcat(*ys) if ys else ca.SX(0, 1)
    zn = fns.update.call(args)[0] if block.n_dstate else ca.SX(0, 1)
    U = ca.vertcat(*u) if u else ca.SX(0, 1)
    return ca.Function(f"{block.name.replace('/', '_')}_step", [z, k, w, U], [zn, y], ["z", "k", "w", "u"],
                       ["z_next", "y"])


def time_block(block, *, jit: str = "auto", repeat: int = 200, batch: int = 50,
               inputs: np.ndarray | None = None) -> list[BlockTiming]:
    """Measure the time per sample (outputs and update) of a discrete symbolic block with
    :func:`~.analysis.measure_execution_time`. Inputs are held at ``inputs`` (all ports
    stacked; default 0), the state starts at ``initial_dstate()`` and evolves by the block's
    update, noise is 0; the symbolic
    equations evaluate every branch (a KBC search always runs its unrolled worst case), so the
    time does not depend on the data. Figures: native C (``jit`` auto/on, when a C compiler
    exists: CasADi's C code compiled by :func:`~.native.build_native`, ``batch`` steps per call
    in its C loop, and one step per call including the ctypes call) and the CasADi VM
    (``batch`` steps per call through ``mapaccum``, and one step per Function call)."""
    import casadi as ca

    from ..analysis.computing_delay import ExecutionTime, measure_execution_time
    from ..native import build_native, compiler

    if block.sample_time is None or block.n_cstate or not block.SYMBOLIC:
        raise ValueError(f"block '{block.name}' is not a discrete symbolic block")
    t0 = time.perf_counter()
    f = block_step_function(block)
    t_sym = time.perf_counter() - t0
    nw, nu = f.size1_in(2), f.size1_in(3)
    z0 = np.asarray(block.initial_dstate(), dtype=float).reshape(-1)
    U = np.zeros(nu) if inputs is None else np.asarray(inputs, dtype=float).reshape(-1)
    if U.size != nu:
        raise ValueError(f"block '{block.name}' has {nu} input elements, got {U.size} input values")
    n_ins = f.n_instructions()
    out = []
    per = lambda et, n, name: ExecutionTime(name, np.asarray(et.samples) / n)
    if jit != "off" and compiler() is not None:
        t1 = time.perf_counter()
        nat = build_native(f)
        t_cc = time.perf_counter() - t1
        W = np.zeros((nw, batch))
        run_b = lambda: nat.run(z0, 0, batch, W, False, U)
        run_1 = lambda: nat.run(z0, 0, 1, W, False, U)
        _, logs, _ = run_b()
        note = "" if np.all(np.isfinite(logs)) else "outputs not finite at the test point"
        et = measure_execution_time(run_b, repeat=repeat, name=block.name)
        out.append(BlockTiming(block.name, block.TYPE, "native C",
                               f"mean per step of {batch} steps in one C call", per(et, batch, block.name),
                               n_ins, t_sym + t_cc, note))
        et = measure_execution_time(run_1, repeat=repeat, name=block.name)
        out.append(BlockTiming(block.name, block.TYPE, "native C",
                               "one step per call, with the Python-to-C call", et, n_ins, t_sym + t_cc, note))
    elif jit == "on":
        raise RuntimeError("realtime 'jit: on' but no C compiler (gcc/cc) was found")
    t1 = time.perf_counter()
    F = f.mapaccum(f"{f.name()}_acc", batch)
    t_map = time.perf_counter() - t1
    Zc = ca.DM(z0)
    Kb = ca.DM(np.arange(batch, dtype=float)).T
    Wb = ca.DM.zeros(nw, batch)
    Ub = ca.DM(np.tile(U.reshape(-1, 1), (1, batch)))
    zeros_w, Udm, k0 = ca.DM.zeros(nw, 1), ca.DM(U), ca.DM(0.0)
    ys = np.asarray(F(Zc, Kb, Wb, Ub)[1], dtype=float)
    note = "" if np.all(np.isfinite(ys)) else "outputs not finite at the test point"
    et = measure_execution_time(lambda: F(Zc, Kb, Wb, Ub), repeat=repeat, name=block.name)
    out.append(BlockTiming(block.name, block.TYPE, "CasADi VM", f"mean per step of {batch} steps in one call",
                           per(et, batch, block.name), n_ins, t_sym + t_map, note))
    et = measure_execution_time(lambda: f(Zc, k0, zeros_w, Udm), repeat=repeat, name=block.name)
    out.append(BlockTiming(block.name, block.TYPE, "CasADi VM", "one step per Function call, with the Python call",
                           et, n_ins, t_sym, note))
    return out


def hard_deadlines(spec: AnalysisSpec, margins: Mapping) -> list[tuple[str, str, float]]:
    """(figure, what it is, value [s]) of every loop: the exact sampled-data margin and the
    Eq. 8.17 first-order bound (the hard deadline of Eq. 8.1 for stability)."""
    out = []
    for lp in spec.loops:
        s, f = margins[lp.name]["sampled"], margins[lp.name].get("first_order")
        out.append((f"{lp.name}: exact sampled-data margin", s.kind, s.value))
        if f is not None:
            out.append((f"{lp.name}: Eq. 8.17 first-order bound", f.kind, f.value))
    return out


def _realtime_section(doc, spec, margins, folder, files, jit_default, say) -> dict:
    from ..analysis.computing_delay import kbc_worst_case_iterations, perceptron_operation_count
    from ..build import build_system
    from ..diagram.reader import load_diagram

    R = spec.realtime
    result: dict = {"examples": {}, "kbc": [], "nn": [], "timing": [], "deadlines": [], "errors": []}
    doc.h("Real-time requirements (Sec. 8.2.3, 8.4, 8.5)")
    if R["examples"]:
        doc.h("Eq. 8.6 and 8.7: ZOH discretisation with a fractional delay", 3)
        fx = SEED_WORKED_EXAMPLES["fractional_delay"]
        cases = fractional_delay_examples()
        result["examples"]["fractional_delay"] = cases
        doc.p(f"{fx['plant']} at Ts = {fx['Ts']:g} s with a computing delay xi: the plant's input is delayed "
              f"by {fx['system_delay']:g} + xi = m Ts + tau, discretised exactly with a zero-order hold "
              f"(fractional_delay_c2d: matrix exponentials, exact, sampled-data). Gain, zeros and poles of the "
              f"pulse transfer function G(z), ours (computed) beside the seed's printed ones "
              f"({fx['source']}; references, not computed).")
        rows = []
        for c in cases:
            o, pr = c["ours"], c["printed"]
            rows.append([c["equation"], f"{c['xi']:g}", f"{c['delay']:g} = {c['whole']} Ts + {c['frac']:.4g}",
                         f"{o['gain']:.4f}", f"{pr['gain']:.4f}", _roots_text(o["zeros"]), _roots_text(pr["zeros"]),
                         _roots_text(o["poles"]), _roots_text(pr["poles"]), "yes" if c["match"] else "NO"])
        doc.table(["equation", "xi [s]", "delay [s]", "gain (ours)", "gain (seed)", "zeros (ours)", "zeros (seed)",
                   "poles (ours)", "poles (seed)", "equal to 4 digits"], rows)
        doc.p(" ".join(f"{c['equation']}: G(z) = {zpk_text(c['ours']['gain'], c['ours']['zeros'], c['ours']['poles'])} "
                       f"(seed: {zpk_text(c['printed']['gain'], c['printed']['zeros'], c['printed']['poles'])})."
                       for c in cases))
        kx = SEED_WORKED_EXAMPLES["kbc_iterations"]
        n_seed = kbc_worst_case_iterations(kx["a0"], kx["b0"], kx["delta"], kx["K"], form="seed")
        n_gen = kbc_worst_case_iterations(kx["a0"], kx["b0"], kx["delta"], kx["K"], c0=kx["c0"], form="general")
        result["examples"]["kbc_iterations"] = {"seed_form": n_seed, "general": n_gen, "printed": kx["printed"]}
        doc.h("Eq. 8.23: worst-case KBC iterations", 3)
        doc.table(["a0", "b0", "c0", "K", "delta", "Eq. 8.23 as printed (ours)", "general form (ours)",
                   f"seed ({kx['source']}; reference)"],
                  [[f"{kx['a0']:g}", f"{kx['b0']:g}", f"{kx['c0']:g}", f"{kx['K']:g}", f"{kx['delta']:g}",
                    str(n_seed), str(n_gen), str(kx["printed"])]])
        px = SEED_WORKED_EXAMPLES["perceptron"]
        oc = perceptron_operation_count(px["N"], px["N1"], px["N2"])
        ocv = perceptron_operation_count(px["N"], px["N1"], px["N2"], vector_dim=px["vector_dim"])
        result["examples"]["perceptron"] = {"count": oc, "vector": ocv, "printed": px["printed"]}
        doc.h("Table 8.3: operations of a three-layer perceptron per step", 3)
        doc.p(f"Forward pass and one back-propagation update, N = {px['N']} INPUT, N1 = {px['N1']} HIDDEN and "
              f"N2 = {px['N2']} OUTPUT scalar nodes (a formula, exact count of the table's algorithm). The seed's "
              f"printed totals ({px['source']}) are references.")
        rows = [[name, *map(str, r)] for name, r in oc.rows.items()]
        rows.append(["total (ours)", str(oc.multiplications), str(oc.additions), str(oc.divisions),
                     str(oc.exponentials)])
        rows.append(["total (seed; reference)", *map(str, px["printed"])])
        rows.append([f"vector nodes of dimension {px['vector_dim']} (Sec. 8.5: 'at least four times'; ours)",
                     str(ocv.multiplications), str(ocv.additions), str(ocv.divisions), str(ocv.exponentials)])
        doc.table(["computation", "multiplications (M)", "additions (A)", "divisions (D)", "exponentials (E)"], rows)

    system = None
    if R["blocks"] or R["timing"]:
        try:
            system = build_system(load_diagram(spec.path))
        except DiagramError as exc:
            result["errors"].append(str(exc))
    coords = [b for b in (system.blocks.values() if system else []) if is_coordinator(b)]
    if system is not None and not coords:
        doc.p(f"The diagram has no coordinator block (types {', '.join(coordinator_types())}): no per-block "
              f"iteration or operation counts and no execution times to measure.")
    if R["blocks"] and coords:
        kbcs = [k for k in (kbc_block_iterations(b) for b in coords) if k is not None]
        result["kbc"] = kbcs
        if kbcs:
            doc.h("Eq. 8.23 for the diagram's KBC blocks", 3)
            doc.p("Worst-case iterations of one search from the block's parameters: Eq. 8.23 as printed "
                  "(K = 0.5), the general form (any K and root c0: slowest path of the decision tree) and the "
                  "block's unrolled worst case, which its symbolic search always runs (min(max_iter, bound), "
                  "with bound expansions and K adaptation), per search and per sample (all channels, elements "
                  "and rounds).")
            rows = []
            for r in kbcs:
                for (label, a0, b0, c0, K, delta, seed, gen, note) in r.searches:
                    rows.append([r.block, r.type, label, f"[{a0:g}, {b0:g}], c0 = {c0:g}", f"{K:g}", f"{delta:g}",
                                 "—" if seed is None else str(seed), str(gen), str(r.max_iter),
                                 str(r.unrolled_per_search), str(r.per_sample), note])
            doc.table(["block", "type", "search", "interval, root", "K", "delta", "Eq. 8.23 as printed",
                       "general form", "max_iter", "block: per search", "block: per sample", "note"], rows)
        nns = [c for c in (nn_block_counts(b) for b in coords) if c is not None]
        result["nn"] = nns
        if nns:
            doc.h("Table 8.3 for the diagram's neural networks", 3)
            rows = []
            for c in nns:
                ins, m, q = c.sizes
                shape = (f"{c.nodes[0]}-{c.nodes[1]}-{c.nodes[2]} nodes (sizes: inputs "
                         f"{_sizes_text(ins)}, hidden {m}, outputs {q}; {c.coupling} coupling)")
                for label, what, oc in c.counts:
                    rows.append([c.block, c.type, shape, label, what, str(oc.multiplications), str(oc.additions),
                                 str(oc.divisions), str(oc.exponentials)])
            doc.table(["network", "type", "structure", "count", "what it is", "M", "A", "D", "E"], rows)

    if R["timing"] and coords:
        jit = R["jit"] or jit_default
        deadlines = hard_deadlines(spec, margins)
        result["deadlines"] = deadlines
        timings = []
        op_inputs, op_text = {}, "all inputs 0"
        if R["operating_point"] is not None:
            say("operating point of the coordinator blocks")
            try:
                op_inputs, op_text = operating_inputs(spec.path, system, coords, R["operating_point"])
            except Exception as exc:  # noqa: BLE001 - keep the zero inputs, and say why
                result["errors"].append(f"operating point: {exc}; inputs held at 0")
        result["operating_point"] = op_text
        for b in coords:
            say(f"execution time of {b.name}")
            try:
                timings += time_block(b, jit=jit, repeat=R["repeat"], batch=R["batch"], inputs=op_inputs.get(b.name))
            except Exception as exc:  # noqa: BLE001 - report it, go on with the other blocks
                result["errors"].append(f"{b.name}: {exc}")
        result["timing"] = timings
        _timing_tables(doc, timings, deadlines, system, R, result["errors"], op_text)
        _write_rows(folder / "execution_time.csv",
                    [{"block": t.block, "type": t.type, "path": t.path, "how": t.how, "median_s": t.time.median,
                      "worst_s": t.time.worst, "q99_s": t.time.quantile(0.99), "repeat": len(t.time.samples),
                      "instructions": t.instructions, "build_s": t.build_seconds, "note": t.note} for t in timings])
        files["timing_csv"] = folder / "execution_time.csv"
    elif result["errors"]:
        doc.p("Not analysed: " + "; ".join(result["errors"]))
    return result


def _sizes_text(ins) -> str:
    ins = tuple(ins)
    if len(set(ins)) == 1:
        return f"{len(ins)} x {ins[0]}"
    return ", ".join(map(str, ins))


def _us(x: float) -> str:
    return f"{x * 1e6:.3g} us"


def operating_inputs(path: str, system, blocks, t_op: float) -> tuple[dict, str]:
    """The input values of ``blocks`` at time ``t_op`` [s] from a short simulation of the
    diagram (CasADi VM, its metrics dropped): {block name: all input ports stacked}, and a
    description of the point."""
    from dataclasses import replace

    from ..diagram.reader import SignalRef, load_diagram
    from ..simulate import simulate

    srcs = {}  # wired inputs only: an unwired one (a port with a default) holds its default value
    for b in blocks:
        for p in b.input_ports():
            if (b.name, p.name) in system.source:
                srcs[(b.name, p.name)] = system.source[(b.name, p.name)]
    Ts = min(b.sample_time for b in blocks)
    duration = t_op if t_op > 0 else Ts
    d = load_diagram(path, {"simulation.duration": duration, "simulation.jit": "off"})
    refs = tuple(SignalRef(blk, port) for blk, port in dict.fromkeys(srcs.values()))
    res = simulate(replace(d, log=refs, metrics=()))
    i = int(np.argmin(np.abs(np.asarray(res.t) - t_op)))
    out = {}
    for b in blocks:
        vals = []
        for p in b.input_ports():
            if (b.name, p.name) in srcs:
                blk, port = srcs[(b.name, p.name)]
                vals.append(np.asarray(res[f"{blk}.{port}"][i], dtype=float).reshape(-1))
            else:
                vals.append(np.broadcast_to(np.asarray(p.default, dtype=float).reshape(-1), (p.size,)).copy())
        out[b.name] = np.concatenate(vals) if vals else np.zeros(0)
    return out, f"inputs: the diagram's own signals at t = {float(res.t[i]):g} s (a short simulation)"


def _timing_tables(doc, timings, deadlines, system, R, errors, op_text="all inputs 0") -> None:
    doc.h("Measured execution time of the coordinator blocks", 3)
    import platform
    doc.p(f"Time per sample of each coordinator block (its outputs and its state update) on this machine "
          f"({platform.machine()}, {platform.python_implementation()} {platform.python_version()}), {R['repeat']} "
          f"timed calls per figure. Test point: {op_text}; the block's initial state, evolved by its update; "
          f"noise 0. These are measurements, not bounds: other processes share the machine, so the worst "
          f"figures include their interference. The symbolic equations evaluate every branch, so a KBC always "
          f"runs its unrolled worst-case search and the time hardly depends on the data. Native C: the block's "
          f"step function generated as C by CasADi and compiled with gcc by the engine's JIT helper, as the "
          f"simulations run (build time: code generation and compilation, near 0 when a cached library is "
          f"reused); CasADi VM: the same function interpreted by CasADi's virtual machine. Batched figures: the "
          f"time of one call running {R['batch']} steps, divided by {R['batch']}; one-step figures include the "
          f"call from Python.")
    rows = [[t.block, t.type, t.path, t.how, _us(t.time.median), _us(t.time.quantile(0.99)), _us(t.time.worst),
             str(t.instructions), f"{t.build_seconds:.2g} s", t.note] for t in timings]
    doc.table(["block", "type", "implementation", "what one sample is", "median", "99 %", "worst", "instructions",
               "build time", "note"], rows)
    if errors:
        doc.p("Not measured: " + "; ".join(errors))
    # the figure set against the deadlines: the batched native time if any, else the batched VM time
    best = {}
    for t in timings:
        if "mean per step" in t.how and (t.block not in best or t.path == "native C"):
            best[t.block] = t
    rows = []
    for name, t in best.items():
        Ts = system.blocks[name].sample_time
        dls = list(deadlines) + [(f"sample time Ts of {name}", "an output later than Ts is lost (Sec. 8.2.4)", Ts)]
        for label, what, value in dls:
            if not (math.isfinite(value) and value > 0):
                rows.append([name, t.path, label, what, _ms(value), "—", "—", "no finite deadline"])
                continue
            r = t.time.against(value)
            rows.append([name, t.path, label, what, _ms(value), f"{100 * r['median_fraction']:.3g} %",
                         f"{100 * r['worst_fraction']:.3g} %", "met" if r["meets_deadline"] else "MISSED"])
    if rows:
        doc.p("Hard deadlines (Eq. 8.1: the largest computing delay the loop tolerates) against the measured "
              "time per step (the batched figure, native C where compiled). The deadline bounds the delay of "
              "the whole controller's output; the coordinator block's share is shown. "
              + ("The loops' deadlines are those of the diagram's analysis loops." if deadlines else
                 "The diagram declares no analysis loop: only the sample time bounds the delay."))
        doc.table(["block", "implementation", "hard deadline", "what it is", "deadline", "median / deadline",
                   "worst / deadline", "worst < deadline"], rows)


def _analysis_grammar():
    """The keys of the ``analysis:`` section, from the key lists above, with their value types and
    meaning for the schema and ``docs/format.md`` (the values are checked by :func:`read_analysis`);
    registered so that every diagram read checks them."""
    from ..diagram.grammar import Either, Items, Key, Mapping, Value

    text, flag = {"type": "string"}, {"type": "boolean"}
    positive = {"type": "number", "exclusiveMinimum": 0}
    overrides = Value({"type": "object"}, "overrides, as with --set: block.param: value")
    at = {"anyOf": [{"enum": ["initial", "steady_state"]}, {"type": "number", "minimum": 0},
                    {"type": "array", "items": {"type": "number", "minimum": 0}}]}
    operating_point = Either((Value(at), Mapping({
        "at": Key(Value(at), doc="initial, steady_state, a time [s] or a list of times (default initial)"),
        "set": Key(overrides, doc="overrides for the linearisation only"),
        "states": Key(Value({"type": "object"}), doc="block -> its state values at the point")},
        where="an analysis 'operating_point'")),
        doc="initial (t = 0), steady_state (the end of a run), a time t [s] (a run up to t), a list of "
            "times (one loop per instant), or {at, set, states}")
    seeds = Value({"type": "array", "items": {"type": "integer", "minimum": 0}},
                  "noise seeds; the metric is averaged over them")
    docs = {
        "name": (text, "the loop's name (a column of the margins table)"),
        "break_at": (text, "where the loop is broken: the computing_delay block (default: the diagram's one) "
                           "or a discrete block's output 'block.port'"),
        "block": (text, "a block that must be on the loop (its controller)"),
        "alpha": (positive, "performance tolerance of Eq. 8.20/8.21 (the pole-displacement bounds)"),
        "seed_bound": (positive, "the bound the seed prints [s], shown beside ours"),
        "doc": (text, "a note"),
        "delay": ({"type": "number", "minimum": 0}, "the delay xi [s] of the observation"),
        "stable": (flag, "what the seed states: stable at that delay"),
        "source": (text, "where the seed states it"),
        "fraction": (text, "the parameter 'block.param' (a computing_delay's) taking the part of xi below Ts"),
        "samples": (text, "the parameter 'block.param' (a delay block's n) taking the whole samples of xi"),
        "metric": (text, "the diagram's metric (the cost J)"),
        "delays": ({"anyOf": [{"type": "array", "items": {"type": "number", "minimum": 0}}, {"type": "object"}]},
                   "the delays [s]: a list, {up_to_margin: factor, points: n} or {from:, to:, step:}"),
        "loop": (text, "the loop whose 'set' applies"),
        "label": (text, "the name shown in the table or legend"),
        "seed": ({"type": "array", "items": {"type": ["number", "null"]}},
                 "the seed's printed figures of this case, one per variant (references only)"),
        "signal": (text, "the simulated signal 'block.port'; the loop's error is signal - reference"),
        "reference": (text, "the reference signal 'block.port'"),
        "below": (positive, "a fraction (< 1) of the exact sampled-data margin simulated below it"),
        "above": (positive, "a fraction (> 1) of the exact sampled-data margin simulated above it"),
        "window": (positive, "the length [s] of the envelope windows of the growth estimate"),
        "examples": (flag, "the seed's worked examples (Eq. 8.6/8.7, 8.23, Table 8.3)"),
        "blocks": (flag, "Eq. 8.23 / Table 8.3 of the diagram's coordinator blocks"),
        "timing": (flag, "measure the coordinator blocks' execution time"),
        "jit": ({"enum": ["auto", "on", "off"]}, "auto: native C when a C compiler exists, and the VM; "
                                                 "on: native C required; off: the CasADi VM only"),
        "repeat": ({"type": "integer", "minimum": 1}, "timed calls per figure"),
        "batch": ({"type": "integer", "minimum": 1}, "steps per call of the batched figures"),
    }

    def leaf(k):
        if k == "set":
            return overrides
        schema, doc = docs.get(k, ({}, ""))
        return Value(schema, doc)

    def mapping(keys, where, doc="", **nested):
        return Mapping({k: Key(nested.get(k, leaf(k))) for k in keys}, where=where, doc=doc)

    variant = mapping(("label", "set"), "an analysis variant", "a curve or column: a label and its overrides")
    observation = mapping(("delay", "stable", "source"), "an analysis loop observation",
                          "a statement of the seed, checked by analysis and simulation")
    case = mapping(("label", "set", "seed"), "an analysis 'losses' case", "a row of the loss table")
    realtime_op = Value({"type": ["number", "null"], "minimum": 0},
                        "inputs of the timed blocks: the diagram's signals at this time [s]; null: all inputs 0")
    return mapping(
        SECTION_KEYS, "the analysis section",
        loops=Items(mapping(LOOP_KEYS, "an analysis loop", "one margins-table column: the diagram's own loop, "
                            "linearised at the operating point and broken at 'break_at'",
                            observations=Items(observation), operating_point=operating_point)),
        operating_point=operating_point,
        delay=mapping(DELAY_KEYS, "analysis 'delay'", "how a delay xi [s] becomes overrides of the diagram"),
        cost=mapping(COST_KEYS, "analysis 'cost'", "the cost J versus delay, one curve per variant",
                     variants=Items(variant), seeds=seeds),
        losses=mapping(LOSS_KEYS, "analysis 'losses'", "a table of the cost with lost outputs",
                       variants=Items(variant), cases=Items(case), seeds=seeds),
        cross_check=mapping(CHECK_KEYS, "analysis 'cross_check'",
                            "simulate just below and above the predicted sampled-data margin"),
        realtime=Either((Value({"type": "boolean"}),
                         mapping(REALTIME_KEYS, "analysis 'realtime'", operating_point=realtime_op)),
                        doc="the real-time section (on by default; false turns it off, a mapping selects its parts)"))


def _register_section():
    from ..diagram.grammar import Section, register_section

    return register_section(Section("analysis", _analysis_grammar(), read_analysis,
                                    "what `coordsim report` computes: loops, delay, cost, losses, cross-check"))


ANALYSIS_SECTION = _register_section()
