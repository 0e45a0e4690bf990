"""A picture of a diagram (``coordsim graph``), laid out by Graphviz's ``dot``.

Signals flow left to right: every block is a box with its input ports on the left, its name,
type and timing in the middle and its output ports on the right; each connection is an edge
from an output port to an input port. Connections that close a loop (found by a depth-first
walk from the sources, so a controller comes before the plant it drives) are drawn as
feedback edges routed back from right to left. Blocks of a flattened sub-diagram
(``servo/ctrl``, ``servo/plant``) sit in a box named after the sub-diagram, nested as deep as
the sub-diagrams are. The fill colour tells the time domain: one shade per sample time for
discrete blocks, orange for continuous ones (continuous state, or a source that is a function
of t), white for stateless blocks without a sample time, which *inherit* the timing of their
inputs (:func:`~coordsim.engine.results.time_domains`); the legend under the picture lists them.

The picture is written as SVG, PNG or PDF (from the file name's suffix) by the ``dot``
program, which must be installed (Graphviz; ``apt-get install graphviz``); a ``.dot``/``.gv``
file name writes the DOT text itself and needs no Graphviz.
"""
from __future__ import annotations

from html import escape
from pathlib import Path

from ..errors import CoordsimError, DiagramError, Problem
from ..results import port_units, time_domains

FORMATS = (".svg", ".png", ".pdf")
SOURCE_FORMATS = (".dot", ".gv")
CONTINUOUS_FILL = "#ffd8a8"
INHERITED_FILL = "#ffffff"
DISCRETE_FILLS = ("#cfe3ff", "#c9f0d3", "#e9d5ff", "#fff1a8", "#ffd1dc", "#c8f1f1", "#e6e0d4", "#dce7b8")
LOOP_EDGE = "#1f5fbf"


class GraphvizMissing(CoordsimError):
    """The ``dot`` program of Graphviz is not installed."""


def block_timing(system) -> dict[str, str]:
    """``block -> "Ts = 0.01 s" | "continuous" | "inherited"``."""
    out = {}
    for name, (domain, _) in time_domains(system).items():
        ts = system.blocks[name].sample_time
        out[name] = f"Ts = {ts:g} s" if domain == "discrete" else domain
    return out


def feedback_edges(system) -> set[tuple[str, str, str, str]]:
    """Connections ``(src block, src port, dst block, dst port)`` that close a loop: the edges
    to a block still being visited in a depth-first walk of the block graph that starts at the
    blocks without inputs (in the diagram's order), then at any block not reached yet."""
    succ: dict[str, list] = {name: [] for name in system.blocks}
    for (db, dp), (sb, sp) in system.source.items():
        succ[sb].append((db, (sb, sp, db, dp)))
    fed = {db for (db, _) in system.source}
    starts = [n for n in system.blocks if n not in fed] + list(system.blocks)
    state: dict[str, int] = {}  # 1 on the stack, 2 done
    back = set()
    for root in starts:
        if root in state:
            continue
        state[root] = 1
        stack = [(root, iter(succ[root]))]
        while stack:
            node, it = stack[-1]
            for nxt, edge in it:
                if state.get(nxt) == 1:
                    back.add(edge)
                elif nxt not in state:
                    state[nxt] = 1
                    stack.append((nxt, iter(succ[nxt])))
                    break
            else:
                state[node] = 2
                stack.pop()
    return back


def to_dot(system):
    """The diagram as a :class:`graphviz.Digraph` (see the module docstring)."""
    import graphviz

    diagram = system.diagram
    timing = block_timing(system)
    units = port_units(system)
    shades = {ts: DISCRETE_FILLS[i % len(DISCRETE_FILLS)]
              for i, ts in enumerate(sorted({b.sample_time for b in system.blocks.values()
                                             if b.sample_time is not None}))}

    def fill(name):
        kind = timing[name]
        if kind == "continuous":
            return CONTINUOUS_FILL
        if kind == "inherited":
            return INHERITED_FILL
        return shades[system.blocks[name].sample_time]

    g = graphviz.Digraph(diagram.name or "diagram")
    g.attr(rankdir="LR", newrank="true", nodesep="0.25", ranksep="0.55", fontname="Helvetica", fontsize="11",
           compound="true")
    g.attr("node", shape="plaintext", fontname="Helvetica", fontsize="9", margin="0")
    g.attr("edge", fontname="Helvetica", fontsize="8", arrowsize="0.6", color="#333333")

    ids = {name: f"b{i}" for i, name in enumerate(system.blocks)}
    in_ports, out_ports = {}, {}
    tree: dict = {}  # sub-diagram nesting: {"": [blocks at this level], "sub": {...}}
    for name, b in system.blocks.items():
        ins, outs = b.input_ports(), b.output_ports()
        in_ports[name] = {p.name: f"i{k}" for k, p in enumerate(ins)}
        out_ports[name] = {p.name: f"o{k}" for k, p in enumerate(outs)}
        node = tree
        parts = name.split("/")
        for part in parts[:-1]:
            node = node.setdefault(part, {})
        node.setdefault("", []).append(name)

    def port_cell(port, key, inputs, block):
        unit = port.unit if inputs else units.get((block, port.name), port.unit)
        text = escape(port.name) + (f" ({port.size})" if port.size > 1 else "")
        if unit:
            text += f' <FONT POINT-SIZE="7" COLOR="#555555">{escape(unit)}</FONT>'
        unwired = inputs and (block, port.name) not in system.source
        if unwired:
            text = f'<FONT COLOR="#888888">{text}</FONT>'
        return f'<TD PORT="{key}" ALIGN="{"LEFT" if inputs else "RIGHT"}">{text}</TD>'

    def label(name):
        b = system.blocks[name]
        ins, outs = b.input_ports(), b.output_ports()
        rows = max(len(ins), len(outs), 1)
        short = name.rsplit("/", 1)[-1]
        middle = (f'<TD ROWSPAN="{rows}" BGCOLOR="{fill(name)}" CELLPADDING="4"><B>{escape(short)}</B><BR/>'
                  f'<FONT POINT-SIZE="8">{escape(type(b).TYPE)}</FONT><BR/>'
                  f'<FONT POINT-SIZE="8" COLOR="#333333">{escape(timing[name])}</FONT></TD>')
        html = []
        for r in range(rows):
            cells = []
            if ins:
                cells.append(port_cell(ins[r], in_ports[name][ins[r].name], True, name) if r < len(ins)
                             else '<TD BORDER="0"></TD>')
            if r == 0:
                cells.append(middle)
            if outs:
                cells.append(port_cell(outs[r], out_ports[name][outs[r].name], False, name) if r < len(outs)
                             else '<TD BORDER="0"></TD>')
            html.append("<TR>" + "".join(cells) + "</TR>")
        return ('<<TABLE BORDER="0" CELLBORDER="1" CELLSPACING="0" CELLPADDING="2" BGCOLOR="#ffffff">'
                + "".join(html) + "</TABLE>>")

    def emit(graph, node, prefix):
        for name in node.get("", []):
            graph.node(ids[name], label=label(name), tooltip=name)
        for part, child in node.items():
            if part == "":
                continue
            path = f"{prefix}{part}"
            with graph.subgraph(name=f"cluster_{path}") as sub:
                sub.attr(label=escape(path), style="rounded,filled", fillcolor="#f7f7f7", color="#999999",
                         fontsize="10", labeljust="l")
                emit(sub, child, path + "/")

    emit(g, tree, "")
    back = feedback_edges(system)
    for (db, dp), (sb, sp) in system.source.items():
        tail, head = f"{ids[sb]}:{out_ports[sb][sp]}:e", f"{ids[db]}:{in_ports[db][dp]}:w"
        if (sb, sp, db, dp) in back:  # drawn from the input back to the output, arrow reversed
            g.edge(f"{ids[db]}:{in_ports[db][dp]}", f"{ids[sb]}:{out_ports[sb][sp]}", dir="back",
                   color=LOOP_EDGE, tooltip=f"{sb}.{sp} -> {db}.{dp} (feedback)")
        else:
            g.edge(tail, head, tooltip=f"{sb}.{sp} -> {db}.{dp}")

    legend = [(f"discrete, Ts = {ts:g} s", colour) for ts, colour in shades.items()]
    kinds = set(timing.values())
    if "continuous" in kinds:
        legend.append(("continuous", CONTINUOUS_FILL))
    if "inherited" in kinds:
        legend.append(("inherited (stateless: the timing of its inputs)", INHERITED_FILL))
    cells = "".join(f'<TD BGCOLOR="{c}" BORDER="1">&nbsp;&nbsp;&nbsp;</TD><TD ALIGN="LEFT">{escape(t)}</TD>'
                    for t, c in legend)
    if back:
        cells += f'<TD><FONT COLOR="{LOOP_EDGE}">&#8592; feedback connection</FONT></TD>'
    g.attr(labelloc="b", labeljust="l",
           label=f'<<TABLE BORDER="0" CELLSPACING="4" CELLPADDING="2"><TR><TD COLSPAN="{2 * len(legend) + bool(back)}" '
                 f'ALIGN="LEFT"><B>{escape(diagram.name or "")}</B></TD></TR><TR>{cells}</TR></TABLE>>')
    return g


def draw_system(system, path: str | Path) -> Path:
    """Write the picture of ``system`` to ``path``: SVG, PNG or PDF by its suffix (needs the
    Graphviz ``dot`` program: :class:`GraphvizMissing` otherwise), or the DOT text for ``.dot``/``.gv``.
    Return the path written."""
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in FORMATS + SOURCE_FORMATS:
        raise DiagramError(Problem(None, f"graph output '{path}': use a .svg, .png or .pdf file name "
                                         f"(or .dot for the Graphviz text)"))
    g = to_dot(system)
    path.parent.mkdir(parents=True, exist_ok=True)
    if suffix in SOURCE_FORMATS:
        path.write_text(g.source)
        return path
    import graphviz

    try:
        data = g.pipe(format=suffix[1:])
    except graphviz.ExecutableNotFound:
        raise GraphvizMissing(
            "coordsim graph needs the 'dot' program of Graphviz to lay out the picture, and it is not on "
            "PATH: install Graphviz (Debian/Ubuntu: apt-get install graphviz; macOS: brew install graphviz; "
            f"conda: conda install graphviz), or write the DOT text with -o {path.with_suffix('.dot').name}") from None
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_bytes(data)
    tmp.replace(path)
    return path
