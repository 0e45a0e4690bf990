"""A picture of a diagram: blocks (with type and sample time), ports and connections."""
from __future__ import annotations

from pathlib import Path

import networkx as nx


def block_graph(system) -> nx.MultiDiGraph:
    """Block-level graph; edges carry ``label = 'out -> in'``."""
    g = nx.MultiDiGraph()
    for name, b in system.blocks.items():
        ts = "continuous" if b.sample_time is None else f"Ts = {b.sample_time:g} s"
        g.add_node(name, type=type(b).TYPE, sample=ts, discrete=b.sample_time is not None)
    for (db, dp), (sb, sp) in system.source.items():
        g.add_edge(sb, db, label=f"{sp} -> {dp}")
    return g


def draw_system(system, path: str | Path) -> None:
    """Write an SVG or PNG drawing of ``system`` to ``path`` (format from the suffix)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    suffix = Path(path).suffix.lower()
    if suffix not in (".svg", ".png", ".pdf"):
        from ..errors import DiagramError, Problem
        raise DiagramError(Problem(None, f"graph output '{path}': use a .svg, .png or .pdf file name"))
    g = block_graph(system)
    try:
        layers = {}
        for depth, gen in enumerate(nx.topological_generations(nx.DiGraph(g))):
            for n in gen:
                layers[n] = depth
    except nx.NetworkXUnfeasible:  # feedback through stateful blocks: layer by BFS from sources
        layers = {}
        roots = [n for n in g if g.in_degree(n) == 0] or [next(iter(g))]
        for r in roots:
            for n, d in nx.single_source_shortest_path_length(g, r).items():
                layers[n] = min(layers.get(n, d), d)
        for n in g:
            layers.setdefault(n, 0)
    nx.set_node_attributes(g, layers, "layer")
    pos = nx.multipartite_layout(g, subset_key="layer")
    n = max(len(g), 2)
    fig, ax = plt.subplots(figsize=(min(4 + 1.6 * n, 24), min(3 + 0.9 * n, 16)))
    colors = ["#cfe3ff" if g.nodes[v]["discrete"] else "#ffe3c4" for v in g]
    labels = {v: f"{v}\n[{g.nodes[v]['type']}]\n{g.nodes[v]['sample']}" for v in g}
    nx.draw_networkx_nodes(g, pos, node_color=colors, node_size=3200, node_shape="s", edgecolors="#444", ax=ax)
    nx.draw_networkx_labels(g, pos, labels, font_size=7, ax=ax)
    nx.draw_networkx_edges(g, pos, arrows=True, arrowsize=14, node_size=3200, node_shape="s",
                           connectionstyle="arc3,rad=0.12", ax=ax)
    edge_labels = {}
    for u, v, data in g.edges(data=True):
        edge_labels.setdefault((u, v), []).append(data["label"])
    nx.draw_networkx_edge_labels(g, pos, {k: "\n".join(v) for k, v in edge_labels.items()},
                                 font_size=6, ax=ax, connectionstyle="arc3,rad=0.12")
    ax.set_title(f"{system.diagram.name}  (blue: discrete, orange: continuous)", fontsize=9)
    ax.axis("off")
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
