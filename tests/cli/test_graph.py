"""coordsim graph: the Graphviz picture's layout (read back from dot's JSON), clusters, timing
labels, formats, and the message when Graphviz is missing."""
from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from coordsim.engine.build import build_system
from coordsim.engine.diagram.reader import load_diagram
from coordsim.engine.report.graph import block_timing, draw_system, feedback_edges, to_dot

ROOT = Path(__file__).resolve().parents[2]
needs_dot = pytest.mark.skipif(shutil.which("dot") is None,
                               reason="Graphviz 'dot' not installed (.ci/run installs it)")


def system(name):
    return build_system(load_diagram(ROOT / "diagrams" / f"{name}.yaml"))


def layout(sys_):
    """dot's own layout: {block: (x, y)}, [(cluster name, bounding box, blocks inside)]."""
    j = json.loads(to_dot(sys_).pipe("json"))
    objects = j["objects"]
    pos = {o["tooltip"]: tuple(map(float, o["pos"].split(","))) for o in objects if "pos" in o and "tooltip" in o}
    clusters = []
    for o in objects:
        if str(o.get("name", "")).startswith("cluster_"):
            inside = [objects[i]["tooltip"] for i in o.get("nodes", []) if "tooltip" in objects[i]]
            clusters.append((o["name"][len("cluster_"):], tuple(map(float, o["bb"].split(","))), inside))
    return pos, clusters


def test_timing_labels_say_inherited_for_stateless_blocks():
    timing = block_timing(system("ch7_thermal_pi"))
    assert timing == {"setpoint": "Ts = 8 s", "pi": "Ts = 8 s", "actuator": "inherited", "boiler": "Ts = 8 s"}
    timing = block_timing(system("ch8_delay_margins"))
    assert timing["arm"] == "continuous" and timing["error"] == "inherited" and timing["servo"] == "Ts = 0.01 s"


def test_feedback_connections_are_the_ones_closing_loops():
    assert feedback_edges(system("ch7_thermal_pi")) == {("boiler", "y", "pi", "y")}
    back = feedback_edges(system("ch8_delay_margins"))
    assert back == {("arm", "q", "servo", "q"), ("arm", "dq", "servo", "dq")}


@needs_dot
def test_signals_flow_left_to_right_and_feedback_runs_back():
    sys_ = system("ch8_delay_margins")
    pos, _ = layout(sys_)
    back = feedback_edges(sys_)
    for (db, dp), (sb, sp) in sys_.source.items():
        if (sb, sp, db, dp) in back:
            assert pos[sb][0] > pos[db][0], f"feedback {sb}.{sp} -> {db}.{dp} should come back from the right"
        else:
            assert pos[sb][0] < pos[db][0], f"{sb}.{sp} -> {db}.{dp} should run left to right"


@needs_dot
def test_sub_diagrams_are_clusters_holding_their_blocks():
    sys_ = system("ch3_robot_kbc")
    pos, clusters = layout(sys_)
    subs = {name.split("/")[0] for name in sys_.blocks if "/" in name}
    assert {c[0] for c in clusters} == subs and len(subs) >= 10
    for name, (x0, y0, x1, y1), inside in clusters:
        assert sorted(inside) == sorted(b for b in sys_.blocks if b.startswith(name + "/"))
        for b in inside:
            x, y = pos[b]
            assert x0 < x < x1 and y0 < y < y1, f"{b} outside the box of {name}"
    for b, (x, y) in pos.items():  # no block of the top level inside a sub-diagram's box
        if "/" not in b:
            assert not any(x0 < x < x1 and y0 < y < y1 for _, (x0, y0, x1, y1), _ in clusters), b


@needs_dot
@pytest.mark.parametrize("suffix, magic", [(".svg", b"<?xml"), (".png", b"\x89PNG"), (".pdf", b"%PDF")])
def test_formats(tmp_path, suffix, magic):
    out = draw_system(system("ch7_thermal_pi"), tmp_path / f"g{suffix}")
    assert out.read_bytes().startswith(magic)


def test_dot_text_needs_no_graphviz_and_has_every_connection(tmp_path):
    sys_ = system("ch8_delay_margins")
    text = draw_system(sys_, tmp_path / "g.dot").read_text()
    assert text.startswith("digraph") and "rankdir=LR" in text
    edges = re.findall(r"^\tb\d+:[io]\d+(?::[ew])? -> b\d+:[io]\d+", text, re.M)
    assert len(edges) == len(sys_.source)


def _cli(*args, env=None, cwd=None):
    return subprocess.run([sys.executable, str(ROOT / "cli.py"), *map(str, args)], capture_output=True, text=True,
                          env=env, cwd=cwd)


@needs_dot
def test_default_output_is_the_results_folder_of_the_diagrams_name(tmp_path):
    proc = _cli("graph", ROOT / "diagrams" / "ch7_thermal_pi.yaml", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert (tmp_path / "results" / "ch7_thermal_pi" / "graph.svg").read_bytes().startswith(b"<?xml")


def test_without_dot_the_command_says_what_to_install(tmp_path):
    bare = tmp_path / "bin"  # a PATH holding only this Python
    bare.mkdir()
    (bare / "python").symlink_to(sys.executable)
    env = {k: v for k, v in os.environ.items() if k != "PATH"} | {"PATH": str(bare)}
    proc = _cli("graph", ROOT / "diagrams" / "ch7_thermal_pi.yaml", "-o", tmp_path / "g.svg", env=env)
    assert proc.returncode == 2
    assert "'dot' program of Graphviz" in proc.stderr and "apt-get install graphviz" in proc.stderr
    assert "Traceback" not in proc.stderr and not (tmp_path / "g.svg").exists()
    bad = _cli("graph", ROOT / "diagrams" / "ch7_thermal_pi.yaml", "-o", tmp_path / "g.jpg")
    assert bad.returncode == 1 and "use a .svg, .png or .pdf" in bad.stderr
