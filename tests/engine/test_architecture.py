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


def _project_sources(root, packages):
    return [p for pkg in packages for p in sorted((root / pkg).rglob("*.py"))]


def private_cross_module_imports(root=ROOT, packages=("engine", "fmus")) -> list[str]:
    """``file:line: from M import _name`` where M is another module of this project (relative, or
    ``coordsim...``): a private name used across modules."""
    found = []
    for path in _project_sources(root, packages):
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if not isinstance(node, ast.ImportFrom):
                continue
            if not (node.level or (node.module or "").split(".")[0] == "coordsim"):
                continue
            for alias in node.names:
                if alias.name.startswith("_") and not alias.name.startswith("__"):
                    found.append(f"{path.relative_to(root)}:{node.lineno}: from {'.' * node.level}"
                                 f"{node.module or ''} import {alias.name}")
    return found


def type_name_tests(root=ROOT, packages=("engine", "fmus")) -> list[str]:
    """``file:line`` where code compares a ``.TYPE`` (a block's type name) to a string literal
    (``==``, ``!=``, ``in``/``not in`` a literal tuple, list or set of strings)."""
    def literal(node):
        if isinstance(node, ast.Constant) and isinstance(node.value, str):
            return True
        return isinstance(node, (ast.Tuple, ast.List, ast.Set)) and any(literal(e) for e in node.elts)

    def is_type(node):
        return isinstance(node, ast.Attribute) and node.attr == "TYPE"

    found = []
    for path in _project_sources(root, packages):
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if not isinstance(node, ast.Compare):
                continue
            operands = [node.left, *node.comparators]
            for (a, b), op in zip(zip(operands, operands[1:]), node.ops):
                if isinstance(op, (ast.Eq, ast.NotEq, ast.In, ast.NotIn)) and (
                        (is_type(a) and literal(b)) or (is_type(b) and literal(a))):
                    found.append(f"{path.relative_to(root)}:{node.lineno}: {ast.unparse(node)}")
    return found


def test_the_scanners_find_what_they_look_for(tmp_path):
    """The two scanners report a planted private import and type-name tests, and nothing else."""
    (tmp_path / "engine").mkdir()
    (tmp_path / "fmus").mkdir()
    (tmp_path / "engine" / "a.py").write_text(
        "from .compiler import _Hidden, Public\nfrom os import _exit\nfrom __future__ import annotations\n"
        "def f(b):\n    return b.TYPE == 'kbc' or type(b).TYPE in ('x', 'y')\n"
        "def g(b):\n    return b.TYPE in NAMES or b.LOOP_BREAK or b.name == 'kbc'\n")
    (tmp_path / "fmus" / "b.py").write_text("from coordsim.engine.batch import _symbolic_block\n"
                                            "ok = 'x' != blk.TYPE\n")
    assert private_cross_module_imports(tmp_path) == [
        "engine/a.py:1: from .compiler import _Hidden",
        "fmus/b.py:1: from coordsim.engine.batch import _symbolic_block"]
    assert [":".join(f.split(":")[:2]) for f in type_name_tests(tmp_path)] == [
        "engine/a.py:5", "engine/a.py:5", "fmus/b.py:2"]


def test_no_private_names_cross_modules():
    """engine/ and fmus/ import no ``_private`` name from another project module: what another
    module needs is public there."""
    found = private_cross_module_imports()
    assert not found, "private names imported across modules:\n" + "\n".join(found)


def test_the_engine_does_not_switch_on_block_type_names():
    """engine/ and fmus/ never compare a block's ``TYPE`` to a string literal: what the engine
    needs to know of a block is a capability or protocol method declared on ``Block``."""
    found = type_name_tests()
    assert not found, "block type names tested:\n" + "\n".join(found)


def block_attribute_probes(root=ROOT, packages=("engine", "fmus")) -> list[str]:
    """``file:line`` of ``getattr(x, "NAME", ...)`` / ``hasattr(x, "NAME")`` where NAME is a
    capability or method :class:`Block` declares: such a name is read as a plain attribute."""
    from coordsim.engine.block import Block

    declared = {n for n in dir(Block) if not n.startswith("__")} | {"n_cstate", "n_dstate", "n_noise"}
    found = []
    for path in _project_sources(root, packages):
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if (isinstance(node, ast.Call) and isinstance(node.func, ast.Name)
                    and node.func.id in ("getattr", "hasattr") and len(node.args) >= 2
                    and isinstance(node.args[1], ast.Constant) and node.args[1].value in declared):
                found.append(f"{path.relative_to(root)}:{node.lineno}: {ast.unparse(node)}")
    return found


def test_block_capabilities_are_read_not_probed(tmp_path):
    """engine/ and fmus/ read what Block declares (capabilities, hooks with defaults) directly, never
    through getattr/hasattr with a default; the scanner finds a planted probe."""
    (tmp_path / "engine").mkdir()
    (tmp_path / "engine" / "a.py").write_text("x = getattr(b, 'HOLDS_RUN_STATE', False)\n"
                                              "y = getattr(exc, 'problem_mark', None)\n")
    assert [f.split(":")[1] for f in block_attribute_probes(tmp_path, ("engine",))] == ["1"]
    found = block_attribute_probes()
    assert not found, "capabilities declared on Block probed with getattr/hasattr:\n" + "\n".join(found)


def test_the_project_cites_nothing_outside_itself():
    """No tracked file refers to the team's notes or the seed's file outside the repository
    (a reason is written where it is needed)."""
    import subprocess

    root = Path(__file__).resolve().parents[2]
    files = subprocess.run(["git", "ls-files"], cwd=root, capture_output=True, text=True, check=True).stdout.split()
    needles = ("design" + ".md", "../" + "shared", "shared/" + "seed")
    bad = []
    for name in files:
        path = root / name
        if path.suffix not in (".py", ".yaml", ".md", ".toml", ".txt", ".c", ".h", ".cfg") or not path.is_file():
            continue
        text = path.read_text(errors="replace")
        bad += [f"{name}: {n}" for n in needles if n in text]
    assert not bad, bad
