"""The package's import structure: no module imports itself through others (no cycles, counting
imports inside functions too), and the kernel (modules directly in engine/) imports no
application subpackage but the diagram model it compiles."""
from __future__ import annotations

import ast
from pathlib import Path

import networkx as nx

ROOT = Path(__file__).resolve().parents[2]
PACKAGES = ("engine", "blocks", "fmus")
APPLICATIONS = ("coordsim.engine.analysis", "coordsim.engine.report", "coordsim.engine.reproduce",
                "coordsim.engine.sweep")


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(["coordsim", *parts])


def _is_package(path: Path) -> bool:
    return path.name == "__init__.py"


def import_graph() -> nx.DiGraph:
    """Module -> modules of this project it imports (anywhere in its source)."""
    files = [p for pkg in PACKAGES for p in (ROOT / pkg).rglob("*.py")] + [ROOT / "cli.py"]
    modules = {_module_name(p): p for p in files}
    g = nx.DiGraph()
    g.add_nodes_from(modules)
    for name, path in modules.items():
        package = name if _is_package(path) else name.rsplit(".", 1)[0]
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            targets: list[str] = []
            if isinstance(node, ast.ImportFrom):
                if node.level:
                    base = package.split(".")
                    base = base[: len(base) - (node.level - 1)]
                    mod = ".".join(base + ([node.module] if node.module else []))
                else:
                    mod = node.module or ""
                targets = [f"{mod}.{a.name}" for a in node.names] + [mod]
            elif isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            for t in targets:
                # the longest project module the name refers to (a submodule or the module itself)
                while t and t not in modules:
                    t = t.rpartition(".")[0]
                if t and t != name and t != "coordsim":
                    g.add_edge(name, t)
                    break
    return g


def test_the_import_graph_is_found():
    g = import_graph()
    assert g.has_edge("coordsim.engine.simulate", "coordsim.engine.build")
    assert g.has_edge("coordsim.engine.report.report", "coordsim.engine.analysis.computing_delay")


def test_no_import_cycles():
    cycles = list(nx.simple_cycles(import_graph()))
    assert not cycles, "import cycles:\n" + "\n".join(" -> ".join(c + [c[0]]) for c in cycles[:20])


def test_the_kernel_imports_no_application():
    g = import_graph()
    kernel = [m for m in g if m.count(".") == 2 and m.startswith("coordsim.engine.")]
    upward = [(m, t) for m in kernel for t in g.successors(m) if t.startswith(APPLICATIONS)]
    assert not upward, upward
