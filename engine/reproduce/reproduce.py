"""Reproduction of the seed's experiments: our measured figures beside the seed's published ones,
whether the seed's claims hold in our runs, and the plots that correspond to the seed's figures.

A diagram may carry a ``reproduce`` section::

    reproduce:
      experiment: "Ch. 3.5 2-link arm, KBC (seed Figs. 3.7-3.10)"
      cases:
        - label: "inexact H, no KBC"
          set: {kbc.enabled: false}            # overrides, as with --set
          diagram: other.yaml                  # optional: run another file (relative to this one)
          figures:
            - {metric: rmse_q1, seed: 0.29228, source: "Sec. 3.5 text", note: "..."}
            - {metric: rmse_q1, index: 1}      # one window of a windowed metric (0-based)
            - {metric: rmse_q, index: 1, element: 0}   # ... and one element of a vector signal
            - {metric: rmse_q1, relative_to: "inexact H, no KBC", seed: 67.0}  # reduction in %
            - {state: nn, elements: ["W[", "theta1["], measure: settling_sample, band: 0.05}
                                               # a block's state trajectory (prefixes of its
                                               # state_names()): the first of its samples after
                                               # which the elements stay within band x their
                                               # largest distance from their final values
            - {analysis: spectral_radius, break_at: pi.u, xi: 0.0, set: {actuator.dead_zone: 0.0}}
                                               # the loop linearised at its initial state
                                               # (engine/analysis), 'set' on top of the case's
      claims:                                  # the seed's qualitative claims, tested on our figures
        - claim: "the KBC lowers the RMS tracking error"
          source: "Sec. 3.5"
          case: "inexact H, KBC"               # where a figure named by a plain string is looked up
          compares: ["inexact H, KBC", "inexact H, no KBC"]  # the cases the seed's sentence
                                               # compares: some holds_if entry must set a figure
                                               # of one against another's (a reduction relative_to
                                               # one reads both); one case: a sentence about one run
          holds_if:                            # every comparison must hold: [figure, op, figure or number]
            - [rmse_q1, "<", {case: "inexact H, no KBC", figure: rmse_q1}]
          diverges: ["-D(G)"]                  # and/or: these cases' runs diverge
          runs_through: ["D(G)"]               # and/or: these cases' runs do not diverge
          expected: fails                      # optional: recorded as not holding here (needs a note)
          note: "why it does not hold: {{rmse_q1}} against {{inexact H, no KBC | rmse_q1}}"
                                               # {{figure}} / {{case | figure}}: the run's number
      plots:                                   # drawn into the Markdown report
        - title: "joint 1 with and without the KBC"
          seed_figure: "Fig. 3.8"
          cases: ["inexact H, no KBC", "inexact H, KBC"]   # default: the first case
          panels: [[traj.y, arm.q[0]], kbc.c]  # a panel per entry; a list overlays signals
          window: [0, 5]                       # optional time window [s]
        - title: "J against the delay"         # a figure against a parameter, one curve per list of cases
          figure: J                            # the figure (label or key) drawn, taken from each case
          x_label: "xi [ms]"
          log_y: true                          # optional
          curves:
            - {label: "no coordinator", cases: ["none, 0 ms", "none, 20 ms"], x: [0, 20]}

A case whose run diverged or failed is left out of a curve, and the plot's caption says so.
``seed`` is the figure printed in the seed (a reference to compare with, never used in a
computation); leave it out where the seed gives only a plot. A figure is named in a claim by its
``label`` or by its key (``metric[index][element]``), as the table prints it. A claim that
cannot be evaluated (a figure not computed, a case not run, a diverged run's figure) says so
instead of holding. ``coordsim reproduce --check`` fails when a verdict differs from the one
the diagram records, so the reproduction can guard against regressions.
:func:`reproduce` runs every case and returns a :class:`Reproduction`; :func:`format_table` and
:func:`write_markdown` present it.
"""
from __future__ import annotations

import functools
import math
import operator
import re
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..diagram.grammar import Items, Key, Mapping, Value, register_section
from ..diagram.grammar import Section as SectionGrammar
from ..diagram.reader import load_diagram
from .. import plotstyle
from ..errors import CoordsimError, DiagramError, DivergenceError, Problem, SourceLocation
from ..simulate import simulate

OPERATORS = {"<": operator.lt, "<=": operator.le, ">": operator.gt, ">=": operator.ge}
SECTION_KEYS = ("experiment", "cases", "claims", "plots")
CASE_KEYS = ("label", "set", "diagram", "figures", "note")
FIGURE_KEYS = ("metric", "seed", "index", "element", "relative_to", "source", "note", "label",
               "state", "elements", "measure", "band", "analysis", "break_at", "xi", "set")
CLAIM_KEYS = ("claim", "source", "note", "case", "holds_if", "diverges", "runs_through", "expected", "compares")
STATE_MEASURES = ("settling_sample",)
ANALYSES = ("spectral_radius",)
NOTE_REF = re.compile(r"\{\{([^{}]*)\}\}")  # {{figure}} or {{case | figure}} in a claim's note
PLOT_KEYS = ("title", "seed_figure", "note", "cases", "panels", "window", "figure", "curves", "x_label", "log_y")
CURVE_KEYS = ("label", "cases", "x")


@dataclass
class Row:
    experiment: str
    case: str
    figure: str
    ours: float | None
    seed: float | None
    source: str = ""
    note: str = ""
    status: str = "ok"  # ok | diverged at ... | failed: ... | metric ... not computed
    diagram: str = ""
    seconds: float = 0.0
    key: str = ""       # metric[index][element]

    @property
    def failed(self) -> bool:
        return self.status != "ok" and not self.status.startswith("diverged")

    @property
    def diverged(self) -> bool:
        return self.status.startswith("diverged")

    @property
    def ratio(self) -> float | None:
        if self.ours is None or self.seed in (None, 0):
            return None
        return self.ours / self.seed


@dataclass
class CaseSpec:
    label: str
    diagram: Path
    overrides: dict
    figures: list = field(default_factory=list)
    windows: dict = field(default_factory=dict)  # metric name -> number of windows
    set_loc: SourceLocation | None = None  # where the case's 'set' is written (problems of an override)


@dataclass(frozen=True)
class FigureRef:
    case: str
    figure: str  # a figure's label or key

    def __str__(self) -> str:
        return f"{self.figure} ({self.case})"


@dataclass
class ClaimSpec:
    claim: str
    source: str
    note: str
    comparisons: list  # (lhs FigureRef | float, op, rhs FigureRef | float)
    diverges: list
    runs_through: list
    case: str | None = None  # where plain figure names are looked up
    expected: bool = True    # False: recorded as not holding in our runs (the note says why)
    compares: list = field(default_factory=list)   # declared: the cases the seed's sentence compares
    reached: set = field(default_factory=set)      # the cases whose figures or runs the tests use
    crossing: bool = False   # some comparison sets a figure of one case against another case's
    note_refs: list = field(default_factory=list)  # (text in the note, FigureRef) for {{...}}

    def cases(self) -> set[str]:
        refs = [x for c in self.comparisons for x in (c[0], c[2]) if isinstance(x, FigureRef)]
        refs += [r for _, r in self.note_refs]
        return {r.case for r in refs} | set(self.diverges) | set(self.runs_through)


@dataclass
class PlotSpec:
    title: str
    seed_figure: str
    note: str
    cases: list
    panels: list  # list of lists of signal names
    window: tuple | None
    figure: str = ""                             # curves: the figure drawn against x
    curves: list = field(default_factory=list)   # curves: (label, [case, ...], [x, ...])
    x_label: str = ""
    log_y: bool = False


@dataclass
class ClaimResult:
    experiment: str
    claim: str
    source: str
    holds: bool | None  # None: could not be evaluated
    evidence: str
    note: str = ""
    expected: bool = True

    @property
    def verdict(self) -> str:
        text = {True: "yes", False: "NO", None: "not evaluated"}[self.holds]
        if self.holds is not None and self.holds != self.expected:
            text += " (unexpected)" if self.holds is False else " (recorded as NO)"
        return text

    @property
    def as_recorded(self) -> bool:
        """The verdict is the one the diagram records (holds, or a recorded failure)."""
        return self.holds is not None and self.holds == self.expected


@dataclass
class PlotData:
    experiment: str
    diagram: str
    title: str
    seed_figure: str
    note: str
    panels: list  # list of lists of (label, t, values) or a string saying why a signal is missing
    window: tuple | None
    curves: list = field(default_factory=list)  # (label, x list, y list, [notes on left-out points])
    x_label: str = ""
    y_label: str = ""
    log_y: bool = False


@dataclass
class Reproduction:
    rows: list[Row] = field(default_factory=list)
    claims: list[ClaimResult] = field(default_factory=list)
    plots: list[PlotData] = field(default_factory=list)

    @property
    def failed(self) -> list[Row]:
        return [r for r in self.rows if r.failed]


@dataclass
class Section:
    experiment: str
    cases: list[CaseSpec]
    claims: list[ClaimSpec]
    plots: list[PlotSpec]


def _cases(path: Path) -> tuple[str, list[CaseSpec]]:
    sec = _section(Path(path))
    return sec.experiment, sec.cases


def _figure_key(fig) -> str:
    if "state" in fig:
        return f"{fig['state']}.{fig.get('measure', 'settling_sample')}"
    if "analysis" in fig:
        return f"{fig['analysis']}({fig.get('break_at', '')})"
    key = str(fig["metric"]) + (f"[{fig['index']}]" if "index" in fig else "")
    return key + (f"[{fig['element']}]" if "element" in fig else "")


def _figure_kind(fig) -> str:
    """'metric' (a metric of the run), 'state' (a measure of a block's state trajectory) or
    'analysis' (a figure of the case's linearised loop)."""
    return next((k for k in ("state", "analysis") if k in fig), "metric")


def _section(path: Path) -> Section:
    d = load_diagram(path)
    section = d.extras.get("reproduce")
    if not section:
        return Section("", [], [], [])
    loc = SourceLocation(str(path))
    if not isinstance(section, dict) or not isinstance(section.get("cases"), list):
        raise DiagramError(Problem(getattr(section, "loc", loc), "'reproduce' needs 'experiment' and a list of 'cases'"))
    unknown = set(section) - set(SECTION_KEYS)
    if unknown:
        raise DiagramError(Problem(getattr(section, "loc", loc), f"unknown key '{sorted(unknown)[0]}' in 'reproduce' "
                                                                 f"(allowed: {', '.join(SECTION_KEYS)})"))
    cases = [_case(path, case, getattr(case, "loc", loc)) for case in section["cases"]]
    names = {c.label: _figure_names(c, getattr(section, "loc", loc)) for c in cases}
    bases = {(c.label, _figure_label(f)): str(f["relative_to"]) for c in cases for f in c.figures
             if "relative_to" in f}
    claims = [_claim(c, getattr(c, "loc", loc), names, bases) for c in _list(section, "claims", loc)]
    plots = [_plot(p, getattr(p, "loc", loc), names) for p in _list(section, "plots", loc)]
    return Section(str(section.get("experiment", d.name)), cases, claims, plots)


def _figure_label(fig) -> str:
    key = _figure_key(fig)
    if "relative_to" in fig:
        return str(fig.get("label", f"reduction of {key} vs '{fig['relative_to']}' [%]"))
    return str(fig.get("label", key))


def _figure_names(case: CaseSpec, loc) -> set:
    """The names by which claims refer to the case's figures: every figure's label, and the
    key of every absolute (not ``relative_to``) figure; a name may mean only one figure."""
    seen: dict[str, int] = {}
    for i, fig in enumerate(case.figures):
        names = {_figure_label(fig)} | (set() if "relative_to" in fig else {_figure_key(fig)})
        for n in names:
            if n in seen and seen[n] != i:
                raise DiagramError(Problem(getattr(fig, "loc", loc), f"reproduce case '{case.label}': two figures "
                                                                     f"are named '{n}'; give one a 'label'"))
            seen[n] = i
    return set(seen)


def _list(section, key, loc):
    value = section.get(key) or []
    if not isinstance(value, list):
        raise DiagramError(Problem(getattr(section, "value_loc", lambda _: loc)(key), f"'reproduce.{key}' must be a list"))
    return value


def _case(path: Path, case, cloc) -> CaseSpec:
    if not isinstance(case, dict) or "label" not in case or not isinstance(case.get("figures"), list):
        raise DiagramError(Problem(cloc, "a reproduce case needs 'label' and a list of 'figures'"))
    unknown = set(case) - set(CASE_KEYS)
    if unknown:
        raise DiagramError(Problem(cloc, f"unknown key '{sorted(unknown)[0]}' in a reproduce case "
                                         f"(allowed: {', '.join(CASE_KEYS)})"))
    if "diagram" in case and not isinstance(case["diagram"], str):
        raise DiagramError(Problem(cloc, f"reproduce case '{case['label']}': 'diagram' must be a file name"))
    target = path.parent / case["diagram"] if "diagram" in case else path
    if not target.is_file():
        raise DiagramError(Problem(cloc, f"reproduce case '{case['label']}': diagram '{case['diagram']}' not found"))
    if "set" in case and not isinstance(case["set"], dict):
        raise DiagramError(Problem(cloc, f"reproduce case '{case['label']}': 'set' must map block.param to values"))
    try:
        windows = {m.name: len(m.windows) for m in load_diagram(target, dict(case.get("set") or {})).metrics}
    except DiagramError as exc:
        raise DiagramError([Problem(cloc, f"reproduce case '{case['label']}': its diagram or 'set' is invalid")]
                           + exc.problems) from None
    for fig in case["figures"]:
        floc = getattr(fig, "loc", cloc)
        if not isinstance(fig, dict) or sum(k in fig for k in ("metric", "state", "analysis")) != 1:
            raise DiagramError(Problem(floc, "a figure needs one of 'metric' (and optionally seed, index, element, "
                                             "relative_to, source, note, label), 'state' (a block, with 'elements' "
                                             "and 'measure') or 'analysis' (with 'break_at')"))
        if "seed" in fig and fig["seed"] is not None and (
                isinstance(fig["seed"], bool) or not isinstance(fig["seed"], (int, float))):
            raise DiagramError(Problem(floc, f"figure '{_figure_key(fig)}': 'seed' (the seed's printed figure) "
                                             f"must be a number, got {fig['seed']!r}"))
        if "metric" not in fig:
            _check_derived_figure(case["label"], fig, floc)
            continue
        extra = sorted(set(fig) & {"elements", "measure", "band", "break_at", "xi", "set"})
        if extra:
            raise DiagramError(Problem(floc, f"figure '{fig['metric']}': '{extra[0]}' belongs to a 'state' or "
                                             f"'analysis' figure, not to a metric"))
        for key in ("index", "element"):
            if key in fig and (isinstance(fig[key], bool) or not isinstance(fig[key], int) or fig[key] < 0):
                raise DiagramError(Problem(floc, f"figure '{fig['metric']}': '{key}' must be a non-negative integer"))
        if not isinstance(fig["metric"], str) or fig["metric"] not in windows:
            raise DiagramError(Problem(floc, f"figure '{fig['metric']}': the case's diagram has no metric "
                                             f"'{fig['metric']}' (metrics: {', '.join(windows) or 'none'})"))
        n_win = windows[fig["metric"]]
        if n_win == 1 and "index" in fig:
            raise DiagramError(Problem(floc, f"figure '{fig['metric']}': the metric has one window, so 'index' "
                                             f"(a window) does not apply; an element of a vector is 'element'"))
        if n_win > 1 and "index" not in fig:
            raise DiagramError(Problem(floc, f"figure '{fig['metric']}': the metric has {n_win} windows; "
                                             f"give 'index' (0 to {n_win - 1})"))
        if n_win > 1 and fig["index"] >= n_win:
            raise DiagramError(Problem(floc, f"figure '{fig['metric']}': 'index: {fig['index']}' is out of range "
                                             f"(the metric has {n_win} windows)"))
    set_loc = case.value_loc("set") if "set" in case and hasattr(case, "value_loc") else cloc
    return CaseSpec(str(case["label"]), target, dict(case.get("set") or {}), list(case["figures"]), windows,
                    set_loc)


def _check_derived_figure(label: str, fig, floc) -> None:
    """The keys of a 'state' or 'analysis' figure (what only the built system can tell, such as
    whether the block exists and has the state elements named, :func:`check_section` checks)."""
    what = f"reproduce case '{label}': figure '{_figure_key(fig)}'"
    wrong = sorted(set(fig) & {"index", "element", "relative_to"})
    if wrong:
        raise DiagramError(Problem(floc, f"{what}: '{wrong[0]}' applies only to a metric figure"))
    if "state" in fig:
        if sorted(set(fig) & {"break_at", "xi", "set"}):
            raise DiagramError(Problem(floc, f"{what}: 'break_at', 'xi' and 'set' belong to an 'analysis' figure"))
        if not isinstance(fig["state"], str) or not fig["state"]:
            raise DiagramError(Problem(floc, f"{what}: 'state' is the name of a block"))
        els = fig.get("elements")
        if not isinstance(els, list) or not els or not all(isinstance(e, str) and e for e in els):
            raise DiagramError(Problem(floc, f"{what}: 'elements' is a non-empty list of prefixes of the block's "
                                             f"state names (e.g. [\"W[\", \"theta1[\"])"))
        if fig.get("measure", "settling_sample") not in STATE_MEASURES:
            raise DiagramError(Problem(floc, f"{what}: 'measure' is one of {', '.join(STATE_MEASURES)}, got "
                                             f"{fig.get('measure')!r}"))
        band = fig.get("band", 0.05)
        if isinstance(band, bool) or not isinstance(band, (int, float)) or not 0.0 < band < 1.0:
            raise DiagramError(Problem(floc, f"{what}: 'band' is a fraction between 0 and 1, got {band!r}"))
        return
    if sorted(set(fig) & {"elements", "measure", "band"}):
        raise DiagramError(Problem(floc, f"{what}: 'elements', 'measure' and 'band' belong to a 'state' figure"))
    if "set" in fig and not isinstance(fig["set"], dict):
        raise DiagramError(Problem(floc, f"{what}: 'set' maps block.param to values (applied on top of the "
                                         f"case's for the analysis only)"))
    if fig["analysis"] not in ANALYSES:
        raise DiagramError(Problem(floc, f"{what}: 'analysis' is one of {', '.join(ANALYSES)}, got "
                                         f"{fig['analysis']!r}"))
    if not isinstance(fig.get("break_at"), str) or not re.fullmatch(r"[^.\s]+(\.[^.\s]+)?", fig["break_at"]):
        raise DiagramError(Problem(floc, f"{what}: 'break_at' is the loop's break element, 'block' or "
                                         f"'block.port'"))
    xi = fig.get("xi", 0.0)
    if isinstance(xi, bool) or not isinstance(xi, (int, float)) or xi < 0:
        raise DiagramError(Problem(floc, f"{what}: 'xi' is a delay >= 0 in s, got {xi!r}"))


def _claim(spec, cloc, names: dict, bases: dict | None = None) -> ClaimSpec:
    if not isinstance(spec, dict) or "claim" not in spec:
        raise DiagramError(Problem(cloc, "a claim needs 'claim' (the seed's statement) and 'holds_if', "
                                         "'diverges' or 'runs_through'"))
    unknown = set(spec) - set(CLAIM_KEYS)
    if unknown:
        raise DiagramError(Problem(cloc, f"claim '{spec['claim']}': unknown key '{sorted(unknown)[0]}' (allowed: "
                                         f"{', '.join(CLAIM_KEYS)})"))
    if spec.get("expected", "holds") not in ("holds", "fails"):
        raise DiagramError(Problem(cloc, f"claim '{spec['claim']}': 'expected' is 'holds' (default) or 'fails', "
                                         f"got {spec['expected']!r}"))
    if spec.get("expected") == "fails" and not spec.get("note"):
        raise DiagramError(Problem(cloc, f"claim '{spec['claim']}': a claim recorded as failing needs a 'note' "
                                         f"with the reason"))
    what = f"claim '{spec['claim']}'"
    default = spec.get("case")
    if default is not None and str(default) not in names:
        raise DiagramError(Problem(cloc, f"{what}: no case '{default}' (cases: {', '.join(names)})"))

    def ref(x):
        if isinstance(x, bool):
            raise DiagramError(Problem(cloc, f"{what}: expected a figure or a number, got {x!r}"))
        if isinstance(x, (int, float)):
            return float(x)
        if isinstance(x, dict) and set(x) == {"case", "figure"}:
            case, fig = str(x["case"]), str(x["figure"])
        elif isinstance(x, str):
            if default is None:
                raise DiagramError(Problem(cloc, f"{what}: figure '{x}' names no case; give the claim a 'case' "
                                                 f"or write {{case: ..., figure: {x}}}"))
            case, fig = str(default), x
        else:
            raise DiagramError(Problem(cloc, f"{what}: a figure is a name, {{case: ..., figure: ...}} or a number, "
                                             f"got {x!r}"))
        if case not in names:
            raise DiagramError(Problem(cloc, f"{what}: no case '{case}' (cases: {', '.join(names)})"))
        if fig not in names[case]:
            raise DiagramError(Problem(cloc, f"{what}: case '{case}' has no figure '{fig}' "
                                             f"(figures: {', '.join(sorted(names[case]))})"))
        return FigureRef(case, fig)

    comparisons = []
    for item in spec.get("holds_if") or []:
        if not isinstance(item, list) or len(item) != 3 or not isinstance(item[1], str) or item[1] not in OPERATORS:
            raise DiagramError(Problem(getattr(item, "loc", cloc), f"{what}: each 'holds_if' entry is "
                                                                    f"[figure, op, figure or number] with op one of "
                                                                    f"{', '.join(OPERATORS)}, got {item!r}"))
        comparisons.append((ref(item[0]), item[1], ref(item[2])))
    runs = {}
    for key in ("diverges", "runs_through"):
        labels = spec.get(key) or []
        if not isinstance(labels, list):
            raise DiagramError(Problem(cloc, f"{what}: '{key}' must be a list of case labels"))
        for label in labels:
            if str(label) not in names:
                raise DiagramError(Problem(cloc, f"{what}: '{key}' names no case '{label}' (cases: {', '.join(names)})"))
        runs[key] = [str(x) for x in labels]
    if not comparisons and not runs["diverges"] and not runs["runs_through"]:
        raise DiagramError(Problem(cloc, f"{what}: nothing to test; give 'holds_if', 'diverges' or 'runs_through'"))
    note_refs = []
    for m in NOTE_REF.finditer(str(spec.get("note", ""))):
        case_part, bar, fig_part = m.group(1).rpartition("|")
        target = {"case": case_part.strip(), "figure": fig_part.strip()} if bar else fig_part.strip()
        note_refs.append((m.group(0), ref(target)))
    bases = bases or {}
    reached = set(runs["diverges"]) | set(runs["runs_through"])

    def origin(x) -> set:  # the cases a figure reads: its own, and the base of a reduction
        if not isinstance(x, FigureRef):
            return set()
        return {x.case} | ({bases[(x.case, x.figure)]} if (x.case, x.figure) in bases else set())

    for lhs, _, rhs in comparisons:
        reached |= origin(lhs) | origin(rhs)
    compares = spec.get("compares")
    if compares is not None:
        if not isinstance(compares, list) or not compares or not all(isinstance(c, str) for c in compares):
            raise DiagramError(Problem(cloc, f"{what}: 'compares' is a list of the case labels whose results the "
                                             f"seed's sentence compares"))
        for c in compares:
            if c not in names:
                raise DiagramError(Problem(cloc, f"{what}: 'compares' names no case '{c}' (cases: {', '.join(names)})"))
        missing = [c for c in compares if c not in reached]
        if missing:
            raise DiagramError(Problem(cloc, f"{what}: the sentence compares case '{missing[0]}' ('compares'), but "
                                             f"no test of the claim reads a figure or run of it"))
    declared = [str(c) for c in compares or []]
    within = set(declared)
    crossing = (any(len((origin(lhs) | origin(rhs)) & within) >= 2 for lhs, _, rhs in comparisons)
                or len(within & (set(runs["diverges"]) | set(runs["runs_through"]))) >= 2)
    if len(within) >= 2 and not crossing:
        raise DiagramError(Problem(cloc, f"{what}: the sentence compares the cases {', '.join(map(repr, declared))} "
                                         f"('compares'), but no 'holds_if' entry sets a figure of one against a "
                                         f"figure of another (each compares figures of one case only)"))
    return ClaimSpec(str(spec["claim"]), str(spec.get("source", "")), str(spec.get("note", "")), comparisons,
                     runs["diverges"], runs["runs_through"], None if default is None else str(default),
                     spec.get("expected", "holds") == "holds", declared, reached, crossing, note_refs)


def _curves_plot(spec, ploc, names: dict) -> PlotSpec:
    what = f"plot '{spec['title']}'"
    curves, cases = [], []
    if not isinstance(spec.get("curves"), list) or not spec["curves"] or "figure" not in spec:
        raise DiagramError(Problem(ploc, f"{what}: a plot of a figure against a parameter needs 'figure' and a "
                                         f"non-empty list of 'curves' ({{label, cases, x}})"))
    fig = str(spec["figure"])
    for cv in spec["curves"]:
        cloc = getattr(cv, "loc", ploc)
        if not isinstance(cv, dict) or set(cv) - set(CURVE_KEYS) or not {"cases", "x"} <= set(cv):
            raise DiagramError(Problem(cloc, f"{what}: a curve is {{label, cases: [...], x: [...]}}, got {cv!r}"))
        cs, xs = cv["cases"], cv["x"]
        if not isinstance(cs, list) or not isinstance(xs, list) or len(cs) != len(xs) or not cs:
            raise DiagramError(Problem(cloc, f"{what}: a curve's 'cases' and 'x' are lists of the same length"))
        for c, x in zip(cs, xs):
            if str(c) not in names:
                raise DiagramError(Problem(cloc, f"{what}: no case '{c}' (cases: {', '.join(names)})"))
            if fig not in names[str(c)]:
                raise DiagramError(Problem(cloc, f"{what}: case '{c}' has no figure '{fig}'"))
            if isinstance(x, bool) or not isinstance(x, (int, float)):
                raise DiagramError(Problem(cloc, f"{what}: 'x' must be numbers, got {x!r}"))
        curves.append((str(cv.get("label", "")), [str(c) for c in cs], [float(x) for x in xs]))
        cases += [str(c) for c in cs]
    return PlotSpec(str(spec["title"]), str(spec.get("seed_figure", "")), str(spec.get("note", "")),
                    list(dict.fromkeys(cases)), [], None, fig, curves, str(spec.get("x_label", "")),
                    bool(spec.get("log_y", False)))


def _plot(spec, ploc, names: dict) -> PlotSpec:
    if isinstance(spec, dict) and "title" in spec and ("curves" in spec or "figure" in spec):
        unknown = set(spec) - set(PLOT_KEYS)
        if unknown or "panels" in spec or "window" in spec:
            bad = sorted(unknown) or ["panels" if "panels" in spec else "window"]
            raise DiagramError(Problem(ploc, f"plot '{spec['title']}': key '{bad[0]}' does not apply to a plot "
                                             f"of a figure against a parameter"))
        return _curves_plot(spec, ploc, names)
    if not isinstance(spec, dict) or "title" not in spec or not isinstance(spec.get("panels"), list) \
            or not spec["panels"]:
        raise DiagramError(Problem(ploc, "a plot needs 'title' and a non-empty list of 'panels' (signal names, or "
                                         "lists of them to overlay)"))
    unknown = set(spec) - set(PLOT_KEYS)
    if unknown:
        raise DiagramError(Problem(ploc, f"plot '{spec['title']}': unknown key '{sorted(unknown)[0]}' (allowed: "
                                         f"{', '.join(PLOT_KEYS)})"))
    cases = [str(c) for c in (spec.get("cases") or list(names)[:1])]
    if not cases:
        raise DiagramError(Problem(ploc, f"plot '{spec['title']}': the section has no case to draw"))
    for c in cases:
        if c not in names:
            raise DiagramError(Problem(ploc, f"plot '{spec['title']}': no case '{c}' (cases: {', '.join(names)})"))
    panels = []
    for p in spec["panels"]:
        sigs = p if isinstance(p, list) else [p]
        if not sigs or not all(isinstance(x, str) and re.fullmatch(r"[^.\s]+\.[^.\s]+", x) for x in sigs):
            raise DiagramError(Problem(ploc, f"plot '{spec['title']}': a panel is a signal 'block.port' or "
                                             f"'block.port[i]', or a list of them, got {p!r}"))
        panels.append([str(x) for x in sigs])
    window = spec.get("window")
    if window is not None:
        if (not isinstance(window, list) or len(window) != 2 or not all(isinstance(v, (int, float)) and
                                                                        not isinstance(v, bool) for v in window)
                or window[0] >= window[1]):
            raise DiagramError(Problem(ploc, f"plot '{spec['title']}': 'window' is [start, stop] in s with "
                                             f"start < stop, got {window!r}"))
        window = (float(window[0]), float(window[1]))
    return PlotSpec(str(spec["title"]), str(spec.get("seed_figure", "")), str(spec.get("note", "")), cases, panels,
                    window)


def _run_case(case: "CaseSpec", keep: set | None) -> tuple:
    """One case run: (status, metrics, derived figures, wall seconds, the signals ``keep``
    names for the plots or None). A divergence or a failure is a status, not an error."""
    t0 = time.perf_counter()
    status, metrics, res = "ok", {}, None
    try:
        res = simulate(load_diagram(case.diagram, case.overrides, source=case.set_loc or "--set"), progress=False)
        metrics = res.metrics
    except DivergenceError as exc:  # a result, not a failure: the seed may say "unstable"
        status = f"diverged at t = {exc.time:.4g} s ({exc.block}.{exc.signal})"
        res = exc.results
        metrics = getattr(res, "metrics", {}) or {}
    except CoordsimError as exc:
        problems = getattr(exc, "problems", None)
        status = "failed: " + ("; ".join(str(p) for p in problems) if problems else str(exc).splitlines()[0])
        res = getattr(exc, "results", None)  # the samples before a failing tick, drawn but not measured
        metrics = {}
    derived = _derived_figures(case, run_ok=status == "ok")
    dt = time.perf_counter() - t0
    return status, metrics, derived, dt, (_keep_signals(res, keep) if keep is not None else None)


def reproduce(paths: list[Path], only: str | None = None, progress=None) -> Reproduction:
    """Run every reproduce case of the given diagrams, then test the claims and gather the plots.

    Failures become rows with their status; a claim whose figures are missing is "not evaluated".
    With ``only``, just the cases (or experiments, or files) whose name contains it run, and only
    the claims and plots whose cases all ran are kept. The cases of all the diagrams run in
    parallel worker processes, one per core (:func:`~coordsim.engine.forkpool.run_tasks`);
    ``progress(label)`` is called as each starts.
    """
    from ..forkpool import run_tasks

    rep = Reproduction()
    plan = []  # (path, section, plotted signals per case, the selected cases)
    for path in paths:
        sec = _section(Path(path))
        plotted = {c: {s for p in sec.plots if c in p.cases for panel in p.panels for s in panel}
                   for c in {c for p in sec.plots if not p.curves for c in p.cases}}
        chosen = [case for case in sec.cases if not (only and only not in sec.experiment and only not in case.label
                                                     and only not in Path(path).stem)]
        plan.append((path, sec, plotted, chosen))
    jobs = [(path, case, plotted.get(case.label)) for path, _, plotted, chosen in plan for case in chosen]
    outcomes = iter(run_tasks([functools.partial(_run_case, case, keep) for _, case, keep in jobs],
                              on_start=(lambda i: progress(f"{Path(jobs[i][0]).stem}: {jobs[i][1].label}"))
                              if progress else None))
    for path, sec, plotted, chosen in plan:
        rows: dict[tuple[str, str], Row] = {}  # (case, figure name) -> row, for the claims
        raw: dict[tuple[str, str], float | None] = {}  # (case, key) -> the metric's value
        status_of: dict[str, str] = {}
        traces: dict[str, object] = {}
        relative: list[tuple[Row, str, str]] = []
        for case in chosen:
            status, metrics, derived, dt, kept = next(outcomes)
            status_of[case.label] = status
            if kept is not None:
                traces[case.label] = kept
            for fig in case.figures:
                row = _figure_row(sec.experiment, case, fig, metrics, status, dt, derived)
                raw.setdefault((case.label, row.key), row.ours)  # the metric's value, for relative_to
                rows[(case.label, row.figure)] = row
                if "relative_to" in fig:  # a reduction against another case, in percent
                    relative.append((row, str(fig["relative_to"]), row.key))
                else:
                    rows[(case.label, row.key)] = row
                rep.rows.append(row)
        for row, other, key in relative:
            base = raw.get((other, key))
            if (other, key) not in raw:
                row.status = f"relative_to: no case '{other}' with figure '{key}'"
                row.ours = None
            elif row.ours is not None and base:
                row.ours = 100.0 * (1.0 - row.ours / base)
            else:
                row.ours = None
        for claim in sec.claims:
            if claim.cases() <= set(status_of):
                rep.claims.append(_evaluate(sec.experiment, claim, rows, status_of))
        for plot in sec.plots:
            if plot.curves and set(plot.cases) <= set(status_of):
                rep.plots.append(_curve_data(sec.experiment, Path(path).stem, plot, rows))
            elif not plot.curves and set(plot.cases) <= set(traces):
                rep.plots.append(_plot_data(sec.experiment, Path(path).stem, plot, traces))
    return rep


def state_history(path: Path, overrides: dict, block: str, prefixes, *, source=None):
    """The named state elements of ``block`` at each of its samples: (names, array of shape
    (samples + 1, elements)), row j the values the block holds during its sample j (j = 0: the
    initial state), the last row the state after the run's final tick. ``prefixes`` selects
    the elements whose names (``Block.state_names()``) start with one of them.

    The diagram runs once more for this (compiled to C or on the CasADi VM; the interpreted
    path is refused), with the same noise as :func:`~coordsim.engine.simulate.simulate`, so
    the trajectory is that of the case's own run. ValueError when the block has no such
    element or the run's path keeps no states."""
    from ..compiler import draw_noise, initial_state
    from ..simulate import compile_diagram

    d = load_diagram(path, overrides, source=source or "--set")
    compiled = compile_diagram(d)
    system, lay = compiled.system, compiled.layout
    if block not in system.blocks:
        raise ValueError(f"no block '{block}' in the diagram")
    b = system.blocks[block]
    names = b.state_names()
    base = [(lay.x[block].start if block in lay.x else None), (lay.z[block].start if block in lay.z else None)]
    picks = []
    for i, nm in enumerate(names):
        if any(nm.startswith(p) for p in prefixes):
            cont = i < b.n_cstate
            picks.append((nm, base[0] + i if cont else base[1] + i - b.n_cstate))
    if not picks:
        raise ValueError(f"block '{block}' has no state element named {' or '.join(repr(p + '...') for p in prefixes)}")
    n = compiled.n_ticks
    S0 = initial_state(system, lay)
    W = draw_noise(system, lay, n, d.sim.seed)
    if compiled.native is not None:
        _, _, states = compiled.native.run(S0, 0, n, W, keep_states=True)
    elif compiled.tick is not None:
        cols, S, m = [], S0, 500
        for k0 in range(0, n, m):
            c = min(m, n - k0)
            fn = compiled.tick.mapaccum("chunk", c, [0], [0])
            out_S, _ = fn(S, np.arange(k0, k0 + c, dtype=float).reshape(1, -1), W[:, k0:k0 + c], np.zeros((0, c)))
            block_states = np.asarray(out_S, dtype=float).reshape(lay.n_state, c)
            cols.append(block_states)
            S = block_states[:, -1]
        states = np.hstack(cols)
    else:
        raise ValueError("a state figure needs a compiled run (the diagram runs on the interpreted path)")
    every = lay.ticks.get(block, 1)
    idx = [i for _, i in picks]
    before = np.hstack([S0[:, None], states[:, :-1]])  # the state during tick k
    hist = before[idx][:, ::every].T
    return [nm for nm, _ in picks], np.vstack([hist, states[idx, -1][None, :]])


def settling_sample(history: np.ndarray, band: float = 0.05) -> int:
    """The first sample j after which a vector trajectory stays near where it ends:
    ||w(i) - w(end)|| <= band * max_k ||w(k) - w(end)|| (Euclidean norm) for every i >= j.
    ``history`` has one row per sample (the last row the final value); 0 if it never moves."""
    e = np.linalg.norm(history - history[-1], axis=1)
    top = float(e.max()) if e.size else 0.0
    if top == 0.0:
        return 0
    outside = np.nonzero(e > band * top)[0]
    return int(outside[-1] + 1) if outside.size else 0


def _derived_figures(case: CaseSpec, run_ok: bool = True) -> dict:
    """The case's 'state' and 'analysis' figures: key -> (value or None, why not). A state
    figure needs a run that went through; an analysis figure does not depend on the run."""
    out, histories = {}, {}
    for fig in case.figures:
        kind = _figure_kind(fig)
        if kind == "metric":
            continue
        key = _figure_key(fig)
        if kind == "state" and not run_ok:
            out[key] = (None, f"{key}: the case's run did not go through")
            continue
        try:
            if kind == "state":
                sel = (fig["state"], tuple(fig["elements"]))
                if sel not in histories:
                    histories[sel] = state_history(case.diagram, case.overrides, fig["state"], fig["elements"],
                                                   source=case.set_loc)[1]
                out[key] = (float(settling_sample(histories[sel], float(fig.get("band", 0.05)))), "")
            else:
                out[key] = (loop_figure(case.diagram, {**case.overrides, **dict(fig.get("set") or {})},
                                        fig["analysis"], fig["break_at"], float(fig.get("xi", 0.0))), "")
        except (ValueError, CoordsimError) as exc:
            out[key] = (None, f"{key}: {str(exc).splitlines()[0]}")
    return out


def loop_figure(path: Path, overrides: dict, analysis: str, break_at: str, xi: float = 0.0) -> float:
    """A figure of the diagram's feedback loop linearised at its initial state and broken at
    ``break_at`` (engine/analysis/linearize.py): ``spectral_radius``, the largest |eigenvalue|
    of the closed loop's monodromy matrix with the delay ``xi`` [s] at the break (> 1: the
    linear loop is unstable)."""
    from ..analysis.linearize import linearize_loop, operating_point

    system, lay, op = operating_point(path, overrides, at="initial")
    loop = linearize_loop(system, lay, op, break_at=break_at, diagram=str(path), overrides=overrides)
    if analysis == "spectral_radius":
        return float(loop.rho(xi))
    raise ValueError(f"unknown analysis '{analysis}'")


def _pick(name, value, fig, n_win: int):
    """(the number a figure names in a metric's value, or None, and why not). The value is a
    list over the windows when there are several, and each window's value a list over the
    elements of a vector signal."""
    if n_win > 1:
        if not isinstance(value, list) or fig.get("index", n_win) >= len(value):
            return None, f"metric '{name}' has no window {fig.get('index')}"
        value = value[fig["index"]]
    if "element" in fig:
        if not isinstance(value, list):
            return None, f"metric '{name}' is of a signal of size 1: 'element: {fig['element']}' does not apply"
        if fig["element"] >= len(value):
            return None, f"'element: {fig['element']}' is out of range: metric '{name}' has {len(value)} elements"
        value = value[fig["element"]]
    if isinstance(value, list):
        return None, f"metric '{name}' is of a vector signal of {len(value)} elements: give 'element'"
    return value, ""


def _figure_row(experiment, case: CaseSpec, fig, metrics, status, dt, derived=None) -> Row:
    if _figure_kind(fig) != "metric":
        value, why = (derived or {}).get(_figure_key(fig), (None, f"{_figure_key(fig)} not computed"))
    else:
        name = fig["metric"]
        value, why = ((None, f"metric '{name}' not computed") if name not in metrics
                      else _pick(name, metrics[name], fig, case.windows.get(name, 1)))
    if value is not None and not isinstance(value, (int, float)):
        value, why = None, f"figure '{_figure_key(fig)}' is not a number"
    key = _figure_key(fig)
    row_status = status if value is not None or status != "ok" else why
    return Row(experiment, case.label, _figure_label(fig), value, fig.get("seed"), str(fig.get("source", "")),
               str(fig.get("note", "")), row_status, str(case.diagram.name), dt, key)


def _evaluate(experiment: str, claim: ClaimSpec, rows: dict, status_of: dict) -> ClaimResult:
    """Test one claim on the figures and run statuses; the evidence lists what was compared."""
    parts, verdicts = [], []

    def value(x):
        if isinstance(x, float):
            return x, _num(x)
        row = rows.get((x.case, x.figure))
        v = None if row is None else row.ours
        if v is not None and not math.isfinite(v):
            v = None
        where = "" if x.case == claim.case else f" ({x.case})"
        if row is not None and row.diverged:  # a metric of the samples before the divergence proves nothing
            return None, f"{x.figure}{where}: the run {row.status}"
        return v, f"{x.figure} = {_num(v)}{where}"

    for lhs, op, rhs in claim.comparisons:
        (a, ta), (b, tb) = value(lhs), value(rhs)
        if a is None or b is None:
            verdicts.append(None)
            parts.append(f"{ta} {op} {tb}: not computed")
            continue
        ok = bool(OPERATORS[op](a, b))
        verdicts.append(ok)
        parts.append(f"{ta} {op} {tb}" + ("" if ok else " (fails)"))
    for label in claim.diverges:
        st = status_of[label]
        ok = None if st.startswith("failed") else st.startswith("diverged")
        verdicts.append(ok)
        parts.append(f"'{label}' {st if ok is not False else 'ran through (fails)'}")
    for label in claim.runs_through:
        st = status_of[label]
        ok = None if st.startswith("failed") else st == "ok" or st.startswith("metric")
        verdicts.append(ok)
        parts.append(f"'{label}' " + ("ran through" if ok else st + (" (fails)" if ok is False else "")))
    holds = False if False in verdicts else (None if None in verdicts else True)
    note = claim.note
    for text, ref in claim.note_refs:  # the numbers a reason states are the run's own
        v, _ = value(ref)
        note = note.replace(text, _num(v), 1)
    if len(parts) > 4:
        failing = [p for p in parts if "(fails)" in p or "not computed" in p]
        shown = (failing or parts)[:3]
        parts = shown + [f"... {len(verdicts)} tests, {verdicts.count(True)} hold"]
    return ClaimResult(experiment, claim.claim, claim.source, holds, "; ".join(parts), note, claim.expected)


def _keep_signals(res, names: set[str]) -> dict:
    """The signals a plot needs from a run (t, values, unit, drawn as steps), or the reason
    one is missing."""
    out = {}
    for name in names:
        if res is None:
            out[name] = "the run failed"
            continue
        try:
            out[name] = (np.asarray(res.t), np.asarray(res[name], dtype=float), res.unit(name), res.steps(name))
        except (KeyError, ValueError, IndexError):
            out[name] = "not logged by the run"
    return out


def _plot_data(experiment: str, stem: str, plot: PlotSpec, traces: dict) -> PlotData:
    panels = []
    for panel in plot.panels:
        lines = []
        for sig in panel:
            for case in plot.cases:
                got = traces[case][sig]
                label = sig if len(plot.cases) == 1 else f"{sig} ({case})"
                lines.append((label, got) if isinstance(got, str) else (label, *got))
        panels.append(lines)
    return PlotData(experiment, stem, plot.title, plot.seed_figure, plot.note, panels, plot.window)


def _curve_data(experiment: str, stem: str, plot: PlotSpec, rows: dict) -> PlotData:
    """A figure against a parameter: per curve the x and the figure of each case; a case whose
    run diverged or failed (or whose figure is missing) is left out, with a note."""
    curves = []
    for label, cases, xs in plot.curves:
        px, py, out = [], [], []
        for case, x in zip(cases, xs):
            row = rows.get((case, plot.figure))
            v = None if row is None else row.ours
            if row is None or row.status != "ok" or v is None or not math.isfinite(v):
                why = "not computed" if row is None else (row.status if row.status != "ok" else "no value")
                out.append(f"{label} at {x:g}: {why}")
                continue
            px.append(x)
            py.append(float(v))
        curves.append((label, px, py, out))
    return PlotData(experiment, stem, plot.title, plot.seed_figure, plot.note, [], None, curves, plot.x_label,
                    plot.figure, plot.log_y)


def _num(v) -> str:
    if v is None:
        return "—"
    if isinstance(v, float) and (math.isnan(v) or math.isinf(v)):
        return str(v)
    return f"{v:.4g}"


def format_table(rep: Reproduction) -> str:
    """Plain text: per experiment the figures (case, figure, ours, seed, ratio, note) and the
    seed's claims (claim, source, whether it holds, evidence); then a summary of the claims."""
    lines = []
    experiments = list(dict.fromkeys([r.experiment for r in rep.rows] + [c.experiment for c in rep.claims]))
    for exp in experiments:
        lines += ["", f"## {exp}"]
        body = [(r.case, r.figure, _num(r.ours), _num(r.seed), _num(r.ratio),
                 r.note if r.status == "ok" else f"{r.status}. {r.note}".strip())
                for r in rep.rows if r.experiment == exp]
        if body:
            lines += _render(("case", "figure", "ours", "seed", "ours/seed", "note"), body)
        claims = [(c.claim, c.source, c.verdict, c.evidence) for c in rep.claims if c.experiment == exp]
        if claims:
            lines += ["", "the seed's claims:"]
            lines += _render(("claim", "source", "holds", "ours"), claims, last=110)
    if rep.claims:
        lines += ["", _claims_summary(rep)]
    return "\n".join(lines).lstrip("\n")


def _claims_summary(rep: Reproduction) -> str:
    n = len(rep.claims)
    yes = sum(c.holds is True for c in rep.claims)
    no = [c for c in rep.claims if c.holds is False]
    na = sum(c.holds is None for c in rep.claims)
    text = f"The seed's claims: {yes} of {n} hold in our runs"
    if no:
        text += f", {len(no)} {'does' if len(no) == 1 else 'do'} not"
    if na:
        text += f", {na} could not be evaluated"
    text += "."
    off = [c for c in rep.claims if not c.as_recorded]
    recorded = sum(not c.expected for c in rep.claims)
    if recorded:
        text += (f" {recorded} {'is' if recorded == 1 else 'are'} recorded in the diagrams as not holding, "
                 f"with the reason.")
    text += (" Every verdict is as recorded." if not off else
             f" {len(off)} verdict(s) differ from what the diagrams record: "
             + "; ".join(f"'{c.claim}' {c.verdict}" for c in off) + ".")
    for c in no:
        text += f"\n  does not hold: {c.claim} ({c.experiment})" + (f" -- {c.note}" if c.note else "")
    return text


def to_json(rep: Reproduction) -> dict:
    """Every figure and every claim of a reproduction as plain JSON-ready data, so that two
    reproductions (of two versions) can be compared: ``figures`` (experiment, diagram, case,
    figure, key, ours, seed, ratio, status, source, note; a number that is not finite is
    ``null``), ``claims`` (experiment, claim, source, holds: true / false / null for not
    evaluated, verdict as printed, recorded: "holds" or "fails" as the diagram records it,
    as_recorded, evidence, reason: the diagram's note) and ``summary`` (counts)."""
    def num(v):
        return None if v is None or not math.isfinite(float(v)) else float(v)

    figures = [{"experiment": r.experiment, "diagram": r.diagram, "case": r.case, "figure": r.figure,
                "key": r.key, "ours": num(r.ours), "seed": num(r.seed), "ratio": num(r.ratio), "status": r.status,
                "source": r.source, "note": r.note} for r in rep.rows]
    claims = [{"experiment": c.experiment, "claim": c.claim, "source": c.source, "holds": c.holds,
               "verdict": c.verdict, "recorded": "holds" if c.expected else "fails", "as_recorded": c.as_recorded,
               "evidence": c.evidence, "reason": c.note} for c in rep.claims]
    summary = {"figures": len(figures), "figures_failed": len(rep.failed), "claims": len(claims),
               "claims_hold": sum(c.holds is True for c in rep.claims),
               "claims_fail": sum(c.holds is False for c in rep.claims),
               "claims_not_evaluated": sum(c.holds is None for c in rep.claims),
               "claims_recorded_as_failing": sum(not c.expected for c in rep.claims),
               "claims_not_as_recorded": sum(not c.as_recorded for c in rep.claims)}
    return {"format": "coordsim-reproduction/1", "summary": summary, "figures": figures, "claims": claims}


def write_json(rep: Reproduction, path: Path) -> Path:
    """Write :func:`to_json` of ``rep`` to ``path`` (UTF-8, indented); returns the path."""
    import json

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(to_json(rep), indent=1, ensure_ascii=False, allow_nan=False) + "\n", encoding="utf-8")
    return path


def _render(header, body, last=80):
    widths = [max(len(str(x)) for x in col) for col in zip(header, *body)]
    widths[-1] = min(widths[-1], last)
    fmt = "  ".join(f"{{:<{w}}}" for w in widths)
    out = [fmt.format(*header), fmt.format(*("-" * w for w in widths))]
    out += [fmt.format(*row) for row in body]
    return out


def write_markdown(rep: Reproduction, path: Path) -> list[Path]:
    """Write the Markdown report and its plots (PNG, in ``<report stem>_figures/`` beside it);
    returns the plot files written."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig_dir = path.parent / f"{path.stem}_figures"
    lines = ["# Reproduction of the seed's experiments", "",
             "Our figures are computed by running the diagrams; the seed's are the values printed in",
             "the dissertation (blank where it gives only a plot). Each experiment lists the seed's",
             "qualitative claims and whether they hold in our runs, and the plots that correspond to",
             "the seed's figures.", ""]
    if rep.claims:
        lines += ["## The seed's claims", "", "| experiment | claim | source | holds | ours |", "|---|---|---|---|---|"]
        lines += [f"| {c.experiment} | {c.claim} | {c.source} | {'**NO**' if c.holds is False else c.verdict} | "
                  f"{c.evidence}{' -- ' + c.note if c.note else ''} |" for c in rep.claims]
        lines += ["", _claims_summary(rep).replace("\n  ", "\n- "), ""]
    written = []
    experiments = list(dict.fromkeys([r.experiment for r in rep.rows]))
    for exp in experiments:
        lines += ["", f"## {exp}", "", "| case | figure | ours | seed | ours/seed | note |", "|---|---|---|---|---|---|"]
        for r in (r for r in rep.rows if r.experiment == exp):
            note = r.note if r.status == "ok" else f"**{r.status}** {r.note}"
            lines.append(f"| {r.case} | {r.figure} | {_num(r.ours)} | {_num(r.seed)} | {_num(r.ratio)} | {note} |")
        for i, plot in enumerate(p for p in rep.plots if p.experiment == exp):
            fig_dir.mkdir(parents=True, exist_ok=True)
            png = fig_dir / f"{plot.diagram}_{i + 1}.png"
            missing = _draw(plot, png)
            written.append(png)
            caption = plot.title + (f" (corresponds to seed {plot.seed_figure})" if plot.seed_figure else "")
            lines += ["", f"![{caption}]({fig_dir.name}/{png.name})", "", f"*{caption}.*"
                      + (f" {plot.note}" if plot.note else "")
                      + "".join(f" {m}." for m in missing)]
    if fig_dir.is_dir():  # never leave a picture of another run
        for old in fig_dir.glob("*.png"):
            if old not in written:
                old.unlink()
    path.write_text("\n".join(lines) + "\n")
    return written


def _draw(plot: PlotData, png: Path) -> list[str]:
    """Draw one plot; returns notes on signals that could not be drawn."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    missing = []
    if plot.curves:
        fig, ax = plt.subplots(figsize=(7, 4))
        for label, xs, ys, out in plot.curves:
            missing += out
            if xs:
                ax.plot(xs, ys, marker="o", lw=1, label=label)
        if plot.log_y and any(y > 0 for c in plot.curves for y in c[2]):
            ax.set_yscale("log")
        ax.set_xlabel(plot.x_label)
        ax.set_ylabel(plot.y_label)
        ax.grid(alpha=0.3)
        if ax.lines:
            ax.legend(fontsize=7)
        fig.suptitle(plot.title + (f" (cf. seed {plot.seed_figure})" if plot.seed_figure else ""), fontsize=9)
        fig.tight_layout()
        plotstyle.save(fig, png)
        plt.close(fig)
        return missing
    fig, axes = plt.subplots(len(plot.panels), 1, figsize=(8, 1.9 * len(plot.panels) + 0.7), sharex=True,
                             squeeze=False)
    for ax, lines in zip(axes[:, 0], plot.panels):
        units, ports = set(), set()
        for line in lines:
            if len(line) == 2:
                missing.append(f"'{line[0]}': {line[1]}")
                continue
            label, t, v, unit, steps = line
            units.add(unit)
            ports.add(label.split(" (")[0].partition(".")[2].split("[")[0])
            mask = np.ones(t.shape, bool) if plot.window is None else (t >= plot.window[0]) & (t <= plot.window[1])
            for i in range(v.shape[1]):
                ax.plot(t[mask], v[mask, i], lw=1, label=label if v.shape[1] == 1 else f"{label}[{i}]",
                        drawstyle="steps-post" if steps else "default")
        units.discard("")  # a signal without a declared unit (a reference from an expression) shares the axis
        if len(units) == 1:  # one unit on the axis: say it, with the port's name if there is one
            ax.set_ylabel((f"{ports.pop()} " if len(ports) == 1 else "") + f"[{units.pop()}]")
        if ax.lines:
            ax.legend(loc="upper right", fontsize=7)
        ax.grid(alpha=0.3)
    axes[-1, 0].set_xlabel("t [s]")
    fig.suptitle(plot.title + (f" (cf. seed {plot.seed_figure})" if plot.seed_figure else ""), fontsize=9)
    fig.tight_layout()
    plotstyle.save(fig, png)
    plt.close(fig)
    return missing


def _derived_figure_problems(path: Path, case: CaseSpec, system) -> list[Problem]:
    """Problems of a case's 'state' and 'analysis' figures that only the built system shows:
    the block is missing, or has no state element of the names given."""
    from ..errors import did_you_mean

    problems = []
    for fig in (f for f in case.figures if _figure_kind(f) != "metric"):
        floc = getattr(fig, "loc", SourceLocation(str(path)))
        what = f"figure '{_figure_key(fig)}' of case '{case.label}'"
        name = fig["state"] if "state" in fig else fig["break_at"].partition(".")[0]
        if name not in system.blocks:
            problems.append(Problem(floc, f"{what}: no block '{name}' in the case's diagram"
                                          + did_you_mean(name, system.blocks)))
        elif "state" in fig and not any(n.startswith(p) for n in system.blocks[name].state_names()
                                        for p in fig["elements"]):
            shown = ", ".join(dict.fromkeys(re.sub(r"\[.*", "[", n) for n in system.blocks[name].state_names()))
            problems.append(Problem(floc, f"{what}: block '{name}' has no state element whose name starts with "
                                          f"{' or '.join(map(repr, fig['elements']))} (its state: {shown or 'none'})"))
    return problems


def _check_cases(path: Path, cases: list) -> list[tuple[int, list, set | None]]:
    """(index, problems, the signal names it logs or None when it does not build) of each
    (index, case) of ``cases``."""
    from ..build import build_system

    out = []
    for index, case in cases:
        problems: list[Problem] = []
        try:
            d = load_diagram(case.diagram, case.overrides, source=case.set_loc or "--set")
            system = build_system(d)
        except DiagramError as exc:
            problems += [Problem(p.location, f"reproduce case '{case.label}': {p.message}", p.block)
                         for p in exc.problems]
            out.append((index, problems, None))
            continue
        for m in d.metrics:  # a window index or element of a metric that is a single number
            width = 1 if m.signal.index is not None else system.out_size(m.signal.block, m.signal.port)
            for fig in (f for f in case.figures if f.get("metric") == m.name):
                what = f"figure '{_figure_key(fig)}' of case '{case.label}': metric '{m.name}' is of a signal of size"
                floc = getattr(fig, "loc", SourceLocation(str(path)))
                if "element" in fig and width == 1:
                    problems.append(Problem(floc, f"{what} 1; 'element' does not apply"))
                elif "element" in fig and fig["element"] >= width:
                    problems.append(Problem(floc, f"{what} {width}; 'element: {fig['element']}' is out of range"))
                elif "element" not in fig and width > 1:
                    problems.append(Problem(floc, f"{what} {width}; give 'element' (0 to {width - 1})"))
        problems += _derived_figure_problems(path, case, system)
        names = set()
        for ref in system.log:
            size = system.out_size(ref.block, ref.port)
            names.add(f"{ref.block}.{ref.port}" + (f"[{ref.index}]" if ref.index is not None else ""))
            if ref.index is None:
                names.update(f"{ref.block}.{ref.port}[{i}]" for i in range(size))
        for alias, ref in d.output_aliases.items():
            inner = f"{ref.block}.{ref.port}"
            if ref.index is not None:  # an exposed element: a signal of size 1
                if f"{inner}[{ref.index}]" in names:
                    names.update({alias, f"{alias}[0]"})
            elif inner in names:
                names.add(alias)
                names.update(alias + n[len(inner):] for n in list(names) if n.startswith(inner + "["))
        out.append((index, problems, names))
    return out


def _slow_blocks(path: Path, seconds: float = 0.02) -> set[str] | None:
    """Names of the blocks of the diagram at ``path`` (as written) whose equations took more
    than ``seconds`` of CPU to write in this process, or None if it does not build. Cases that
    set the same values on these share a task of :func:`check_parts`: a worker writes them once
    (the other blocks are quick to build again with each case's values)."""
    from .. import symbolic
    from ..build import build_system

    try:
        system = build_system(load_diagram(path))  # its blocks are those validate built already
    except DiagramError:
        return None
    return {name for name, b in system.blocks.items()
            if b.SYMBOLIC and symbolic.functions(b).build_seconds > seconds}


def check_parts(path: Path):
    """The check of :func:`check_section` as independent tasks and the step that joins their
    results: ``(tasks, combine)``, ``combine([task() for task in tasks])`` returns the number of
    cases or raises the DiagramError. Cases that set the same values on the blocks slow to
    build (:func:`_slow_blocks`) are one task: one worker writes those blocks once. Structural
    problems of the section are raised here."""
    sec = _section(Path(path))
    heavy = _slow_blocks(Path(path))
    groups: dict[str, list] = {}
    for index, case in enumerate(sec.cases):
        mine = sorted((k, v) for k, v in case.overrides.items() if heavy is None or k.rpartition(".")[0] in heavy)
        groups.setdefault(repr((str(case.diagram), mine)), []).append((index, case))
    parts = list(groups.values())
    if not heavy and len(parts) == 1:  # every block quick to build: the cases shared out evenly
        from ..forkpool import available_workers

        n = available_workers()
        parts = [c for c in (parts[0][i::n] for i in range(n)) if c]
    tasks = [functools.partial(_check_cases, Path(path), cases) for cases in parts]

    def combine(results) -> int:
        problems: list[Problem] = []
        logged: dict[str, set] = {}
        by_index = {index: (probs, names) for part in results for index, probs, names in part}
        for index, case in enumerate(sec.cases):  # in the section's order
            probs, names = by_index[index]
            problems += probs
            if names is not None:
                logged[case.label] = names
        for plot in sec.plots:
            for case in plot.cases:
                if case not in logged:
                    continue
                for sig in (s for panel in plot.panels for s in panel):
                    if sig not in logged[case]:
                        problems.append(Problem(SourceLocation(str(path)), f"plot '{plot.title}': signal '{sig}' is not "
                                                                           f"logged by case '{case}' (add it to 'log:')"))
        if problems:
            raise DiagramError(problems)
        return len(sec.cases)

    return tasks, combine


def check_section(path: Path) -> int:
    """Validate the reproduce section of ``path`` (DiagramError listing every problem found):
    its structure, and for every case that the diagram builds with the case's ``set`` and that
    the signals its plots draw are logged. Returns the number of cases. The cases are checked
    in parallel worker processes (:func:`~coordsim.engine.forkpool.run_tasks`)."""
    from ..forkpool import run_tasks

    tasks, combine = check_parts(path)
    return combine(run_tasks(tasks))


def seed_diagrams(root: Path) -> list[Path]:
    """The bundled diagrams that carry a reproduce section, in chapter order."""
    return sorted(p for p in (root / "diagrams").glob("*.yaml") if "reproduce:" in p.read_text())


def _grammar() -> Mapping:
    """The keys of the ``reproduce:`` section (its values are checked by :func:`check_section`)."""
    text, number, any_ = Value({"type": "string"}), Value({"type": ["number", "null"]}), Value()
    index = Value({"type": "integer", "minimum": 0})
    overrides = Value({"type": "object"}, "overrides, as with --set: block.param: value")
    labels = Value({"type": "array", "items": {"type": "string"}})
    types = {"experiment": text, "label": text, "set": overrides, "diagram": text, "note": text, "metric": text,
             "seed": number, "index": index, "element": index, "relative_to": text, "source": text,
             "claim": text, "case": text, "holds_if": Value({"type": "array"}), "diverges": labels,
             "runs_through": labels, "expected": Value({"enum": ["holds", "fails"]}), "title": text,
             "seed_figure": text, "cases": labels, "panels": Value({"type": "array"}),
             "figure": text, "x_label": text, "log_y": Value({"type": "boolean"}),
             "x": Value({"type": "array", "items": {"type": "number"}}),
             "window": Value({"type": "array", "items": {"type": "number"}, "minItems": 2, "maxItems": 2}),
             "state": text, "elements": labels, "measure": Value({"enum": list(STATE_MEASURES)}),
             "band": Value({"type": "number", "exclusiveMinimum": 0, "exclusiveMaximum": 1}),
             "analysis": Value({"enum": list(ANALYSES)}), "break_at": text,
             "xi": Value({"type": "number", "minimum": 0}), "compares": labels}

    docs = {
        "section": {"experiment": "the seed's experiment, as the tables name it (e.g. Ch. 3.5 linear plant)",
                    "cases": "the runs of the experiment, each the diagram with its overrides",
                    "claims": "the seed's statements, tested on the cases' figures",
                    "plots": "figures drawn into the report, each beside the seed's figure it corresponds to"},
        "case": {"label": "the case's name (unique in the section), used by claims and plots",
                 "set": "overrides for this case, as with --set: block.param: value",
                 "diagram": "another diagram file for this case (default: this one)",
                 "figures": "the numbers taken from the case's run, each beside the seed's",
                 "note": "what the case is, in words"},
        "figure": {"metric": "a metric of the diagram whose value is the figure",
                   "seed": "the seed's published number (null where the seed only plots)",
                   "index": "which window of the metric (0 = first)",
                   "element": "which element of a metric of a vector signal",
                   "relative_to": "another case: the figure is the percent reduction against that case's",
                   "source": "where the seed prints the number (table, figure, page)",
                   "note": "why the number may differ, or how it is read",
                   "label": "the figure's name in tables and claims",
                   "state": "a block whose state trajectory gives the figure (with elements and measure)",
                   "elements": "name prefixes of the block's state elements the figure reads",
                   "measure": "how a state trajectory becomes a number (settling_sample)",
                   "band": "settling band, as a fraction of the largest distance from the final value",
                   "analysis": "a figure of the linearised loop (spectral_radius)",
                   "break_at": "where the loop of an analysis figure is broken (block or block.port)",
                   "xi": "computing delay for an analysis figure [s]",
                   "set": "overrides for an analysis figure, on top of the case's"},
        "claim": {"claim": "the seed's statement, in its words",
                  "source": "where the seed states it",
                  "note": "the reason a claim does not hold ({{figure}} and {{case | figure}} take the run's numbers)",
                  "case": "the case whose figures a claim's holds_if names without a case",
                  "holds_if": "comparisons of figures that must all hold: [left, operator, right]",
                  "diverges": "cases whose runs must diverge",
                  "runs_through": "cases whose runs must not diverge",
                  "expected": "the recorded verdict (fails: the claim does not hold in our runs)",
                  "compares": "the cases the seed's sentence compares; holds_if must set figures of one against another"},
        "plot": {"title": "the figure's title", "seed_figure": "the seed's figure it corresponds to",
                 "note": "what the figure shows", "cases": "the cases drawn",
                 "panels": "one panel per entry: a signal block.port[i], or a list of them",
                 "window": "[start, stop] of the time axis [s]",
                 "figure": "with curves: the figure drawn against a parameter",
                 "curves": "a figure against a parameter: one curve per entry",
                 "x_label": "the x axis of a figure against a parameter", "log_y": "a logarithmic y axis"},
        "curve": {"label": "the curve's name", "cases": "the cases of the curve, one per point",
                  "x": "the parameter's value of each case"}}

    def mapping(keys, where, kind, **nested):
        return Mapping({k: Key(nested.get(k, types.get(k, any_)), doc=docs[kind].get(k, "")) for k in keys},
                       where=where)

    figure = mapping(FIGURE_KEYS, "a reproduce figure", "figure")
    case = mapping(CASE_KEYS, "a reproduce case", "case", figures=Items(figure))
    return mapping(SECTION_KEYS, "the reproduce section", "section", cases=Items(case),
                   claims=Items(mapping(CLAIM_KEYS, "a reproduce claim", "claim")),
                   plots=Items(mapping(PLOT_KEYS, "a reproduce plot", "plot",
                                       curves=Items(mapping(CURVE_KEYS, "a curve of a reproduce plot", "curve")))))


REPRODUCE_SECTION = register_section(SectionGrammar(
    "reproduce", _grammar(), check_section,
    "the seed's experiments: cases run, figures beside the seed's, claims tested (coordsim reproduce)",
    parts=check_parts))
