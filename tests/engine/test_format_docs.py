"""The reference page of the diagram format (docs/format.md) is generated from the grammar and
checked in; it may not go stale, and it names every key the reader knows."""
from __future__ import annotations

from pathlib import Path

from coordsim.cli import main as cli_main
from coordsim.engine.diagram import grammar
from coordsim.engine.diagram.schema import diagram_markdown

ROOT = Path(__file__).resolve().parents[2]
DOC = ROOT / "docs" / "format.md"


def _paths(node, prefix: str, out: set) -> None:
    """Every key path of the grammar, written as the page writes them."""
    if isinstance(node, grammar.Items):
        _paths(node.item, prefix + "[]", out)
    elif isinstance(node, grammar.Either):
        for option in node.options:
            if isinstance(option, grammar.Mapping):
                _paths(option, prefix, out)
    elif isinstance(node, grammar.Mapping):
        for name, key in node.keys.items():
            out.add(f"{prefix}.{name}")
            _paths(key.node, f"{prefix}.{name}", out)


def test_the_checked_in_page_is_the_generated_one():
    generated = diagram_markdown()
    assert DOC.read_text() == generated, (
        "docs/format.md is stale: regenerate it with `coordsim schema --markdown -o docs/format.md`")


def test_the_page_names_every_key_of_every_section():
    page = diagram_markdown()
    top = grammar.diagram_grammar()
    assert {"analysis", "reproduce", "simulation", "metrics"} <= set(top.keys)
    for name, key in top.keys.items():
        assert f"| `{name}` |" in page
        paths: set = set()
        _paths(key.node, name, paths)
        for path in paths:
            assert f"| `{path}` |" in page, path
        if paths:
            assert f"## `{name}:`" in page
    # values in words, from the declared schemas
    assert "| `simulation.duration` | number > 0 | yes | simulated time [s] |" in page
    assert "one of `rk4`, `cvodes`, `idas`" in page


def test_schema_markdown_prints_the_page(capsys, tmp_path):
    assert cli_main(["schema", "--markdown"]) == 0
    assert capsys.readouterr().out == diagram_markdown()
    assert cli_main(["schema", "--markdown", "-o", str(tmp_path / "f.md")]) == 0
    assert (tmp_path / "f.md").read_text() == diagram_markdown()


def test_the_schema_types_the_analysis_and_reproduce_keys():
    import jsonschema
    import yaml

    from coordsim.engine.diagram.schema import diagram_schema

    validator = jsonschema.Draft202012Validator(diagram_schema())
    good = yaml.safe_load((ROOT / "diagrams" / "examples" / "msd_pi_delay.yaml").read_text())
    assert not list(validator.iter_errors(good))
    for section, path, value in (("analysis", ("cross_check", "below"), "half"),
                                 ("analysis", ("realtime",), {"repeat": 0}),
                                 ("analysis", ("cost",), {"metric": "J", "seeds": ["a"]}),
                                 ("analysis", ("operating_point",), "sometime"),
                                 ("reproduce", ("claims",), [{"claim": "x", "expected": "maybe"}])):
        bad = yaml.safe_load(yaml.safe_dump(good))
        node = bad.setdefault(section, {})
        for key in path[:-1]:
            node = node.setdefault(key, {})
        node[path[-1]] = value
        assert list(validator.iter_errors(bad)), (section, path, value)
