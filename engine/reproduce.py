"""Reproduction of the seed's experiments: our measured figures beside the seed's published ones.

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

``seed`` is the figure printed in the seed (a reference to compare with, never used in a
computation); leave it out where the seed gives only a plot. :func:`reproduce` runs every case
and returns rows; :func:`format_table` and :func:`write_markdown` present them.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from pathlib import Path

from .diagram import load_diagram
from .errors import CoordsimError, DiagramError, DivergenceError, Problem, SourceLocation
from .simulate import simulate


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

    @property
    def failed(self) -> bool:
        return self.status != "ok" and not self.status.startswith("diverged")
    diagram: str = ""
    seconds: float = 0.0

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


def _cases(path: Path) -> tuple[str, list[CaseSpec]]:
    d = load_diagram(path)
    section = d.extras.get("reproduce")
    if not section:
        return "", []
    loc = SourceLocation(str(path))
    if not isinstance(section, dict) or not isinstance(section.get("cases"), list):
        raise DiagramError(Problem(getattr(section, "loc", loc), "'reproduce' needs 'experiment' and a list of 'cases'"))
    out = []
    for case in section["cases"]:
        cloc = getattr(case, "loc", loc)
        if not isinstance(case, dict) or "label" not in case or not isinstance(case.get("figures"), list):
            raise DiagramError(Problem(cloc, "a reproduce case needs 'label' and a list of 'figures'"))
        unknown = set(case) - {"label", "set", "diagram", "figures", "note"}
        if unknown:
            raise DiagramError(Problem(cloc, f"unknown key '{sorted(unknown)[0]}' in a reproduce case "
                                             f"(allowed: label, set, diagram, figures, note)"))
        target = path.parent / case["diagram"] if "diagram" in case else path
        if not target.is_file():
            raise DiagramError(Problem(cloc, f"reproduce case '{case['label']}': diagram '{case['diagram']}' not found"))
        if "set" in case and not isinstance(case["set"], dict):
            raise DiagramError(Problem(cloc, f"reproduce case '{case['label']}': 'set' must map block.param to values"))
        if "diagram" in case and not isinstance(case["diagram"], str):
            raise DiagramError(Problem(cloc, f"reproduce case '{case['label']}': 'diagram' must be a file name"))
        for fig in case["figures"]:
            floc = getattr(fig, "loc", cloc)
            if not isinstance(fig, dict) or "metric" not in fig:
                raise DiagramError(Problem(floc, "a figure needs 'metric' (and optionally seed, index, element, "
                                                 "relative_to, source, note)"))
            for key in ("index", "element"):
                if key in fig and (isinstance(fig[key], bool) or not isinstance(fig[key], int) or fig[key] < 0):
                    raise DiagramError(Problem(floc, f"figure '{fig['metric']}': '{key}' must be a non-negative integer"))
            if "seed" in fig and fig["seed"] is not None and (
                    isinstance(fig["seed"], bool) or not isinstance(fig["seed"], (int, float))):
                raise DiagramError(Problem(floc, f"figure '{fig['metric']}': 'seed' (the seed's printed figure) must "
                                                 f"be a number, got {fig['seed']!r}"))
        out.append(CaseSpec(str(case["label"]), target, dict(case.get("set") or {}), list(case["figures"])))
    return str(section.get("experiment", d.name)), out


def reproduce(paths: list[Path], only: str | None = None, progress=None) -> list[Row]:
    """Run every reproduce case of the given diagrams; failures become rows with their status."""
    rows: list[Row] = []
    for path in paths:
        experiment, cases = _cases(Path(path))
        values: dict[tuple[str, str], float | None] = {}  # (case label, figure key) -> our value
        relative: list[tuple[Row, str, str]] = []
        for case in cases:
            if only and only not in experiment and only not in case.label and only not in Path(path).stem:
                continue
            if progress:
                progress(f"{Path(path).stem}: {case.label}")
            t0 = time.perf_counter()
            status, metrics = "ok", {}
            try:
                res = simulate(case.diagram, case.overrides)
                metrics = res.metrics
            except DivergenceError as exc:  # a result, not a failure: the seed may say "unstable"
                status = f"diverged at t = {exc.time:.4g} s ({exc.block}.{exc.signal})"
                metrics = getattr(exc.results, "metrics", {}) or {}
            except CoordsimError as exc:
                problems = getattr(exc, "problems", None)
                status = "failed: " + ("; ".join(str(p) for p in problems) if problems else str(exc).splitlines()[0])
                metrics = getattr(getattr(exc, "results", None), "metrics", {}) or {}
            dt = time.perf_counter() - t0
            for fig in case.figures:
                name = fig["metric"]
                value = metrics.get(name)
                for key in ("index", "element"):  # a window of a windowed metric, then an element
                    if isinstance(value, list) and key in fig:
                        value = value[fig[key]] if fig[key] < len(value) else None
                label = name + (f"[{fig['index']}]" if "index" in fig else "")
                if value is not None and not isinstance(value, (int, float)):
                    value = None
                key = label + (f"[{fig['element']}]" if "element" in fig else "")
                values[(case.label, key)] = value
                row_status = status if value is not None or status != "ok" else f"metric '{name}' not computed"
                row = Row(experiment, case.label, fig.get("label", key), value, fig.get("seed"),
                          str(fig.get("source", "")), str(fig.get("note", "")), row_status,
                          str(case.diagram.name), dt)
                if "relative_to" in fig:  # a reduction against another case, in percent
                    relative.append((row, str(fig["relative_to"]), key))
                    row.figure = fig.get("label", f"reduction of {key} vs '{fig['relative_to']}' [%]")
                rows.append(row)
        for row, other, key in relative:
            if (other, key) not in values:
                row.status = f"relative_to: no case '{other}' with figure '{key}'"
                row.ours = None
            elif row.ours is not None and values[(other, key)]:
                row.ours = 100.0 * (1.0 - row.ours / values[(other, key)])
            else:
                row.ours = None
    return rows


def _num(v) -> str:
    if v is None:
        return "—"
    if isinstance(v, float) and (math.isnan(v) or math.isinf(v)):
        return str(v)
    return f"{v:.4g}"


def format_table(rows: list[Row]) -> str:
    """A plain-text table: experiment, case, figure, ours, seed, ratio, note."""
    header = ("case", "figure", "ours", "seed", "ours/seed", "note")
    lines = []
    current = None
    body = []
    for r in rows:
        if r.experiment != current:
            if body:
                lines += _render(header, body)
                body = []
            lines.append("")
            lines.append(f"## {r.experiment}")
            current = r.experiment
        note = r.note if r.status == "ok" else f"{r.status}. {r.note}".strip()
        body.append((r.case, r.figure, _num(r.ours), _num(r.seed), _num(r.ratio), note))
    if body:
        lines += _render(header, body)
    return "\n".join(lines).lstrip("\n")


def _render(header, body):
    widths = [max(len(str(x)) for x in col) for col in zip(header, *body)]
    widths[-1] = min(widths[-1], 80)
    fmt = "  ".join(f"{{:<{w}}}" for w in widths)
    out = [fmt.format(*header), fmt.format(*("-" * w for w in widths))]
    out += [fmt.format(*row) for row in body]
    return out


def write_markdown(rows: list[Row], path: Path) -> None:
    lines = ["# Reproduction of the seed's experiments", "",
             "Our figures are computed by running the diagrams; the seed's are the values printed in",
             "the dissertation (blank where it gives only a plot).", ""]
    current = None
    for r in rows:
        if r.experiment != current:
            lines += ["", f"## {r.experiment}", "", "| case | figure | ours | seed | ours/seed | note |",
                      "|---|---|---|---|---|---|"]
            current = r.experiment
        note = r.note if r.status == "ok" else f"**{r.status}** {r.note}"
        lines.append(f"| {r.case} | {r.figure} | {_num(r.ours)} | {_num(r.seed)} | {_num(r.ratio)} | {note} |")
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    Path(path).write_text("\n".join(lines) + "\n")


def check_section(path: Path) -> int:
    """Validate the reproduce section of ``path`` (DiagramError if bad); the number of cases."""
    return len(_cases(Path(path))[1])


def seed_diagrams(root: Path) -> list[Path]:
    """The bundled diagrams that carry a reproduce section, in chapter order."""
    return sorted(p for p in (root / "diagrams").glob("*.yaml") if "reproduce:" in p.read_text())
