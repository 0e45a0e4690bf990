"""Bounded input: what a hostile or broken file can make `validate` (and a run) do is bounded,
and every refusal is a located problem, never an internal error.

Alias expansion ("billion laughs") and nesting depth are bounded by the YAML loader; every time
a file gives (duration, dt, max_step, sample times) is range-checked before use, so tick and
substep counts are finite; a referenced file that is not a diagram is refused without quoting
it; an internal error in one file still lets `validate` report the next; the modelDescription
DOCTYPE/ENTITY refusal works on the decoded document; sweeps refuse grids, samples and seed
ranges beyond their limit before building them.
"""
from __future__ import annotations

import re
import resource
import subprocess
import sys
import textwrap
import time
import zipfile
from pathlib import Path

import pytest

from coordsim.engine.diagram.yamlsrc import MAX_ALIAS_NODES, MAX_DEPTH, load_marked, load_value
from coordsim.engine.errors import DiagramError
from coordsim.engine.sweep import sweep as sw
from coordsim.engine.timebase import MAX_TIME, MIN_TIME, tick_count
from coordsim.engine.validate import check
from coordsim.fmus import FmuArchiveError
from coordsim.fmus.archive import refuse_dtd

ROOT = Path(__file__).resolve().parents[2]
PI = (ROOT / "diagrams" / "ch7_thermal_pi.yaml").read_text()


def _problems(path) -> list[str]:
    return [f"{p.location}: {p.message}" for p in check(path).problems]


# --------------------------------------------------------------------------- alias bombs


def _bomb(levels: int, fan: int = 10) -> str:
    lines = ["parameters:", "  l0: &l0 [" + ", ".join(["x"] * fan) + "]"]
    lines += [f"  l{i}: &l{i} [" + ", ".join([f"*l{i - 1}"] * fan) + "]" for i in range(1, levels)]
    body = re.sub(r"description: >\n(  .*\n)+", "", PI)
    return "\n".join(lines) + f"\ndescription: *l{levels - 1}\n" + body


def test_alias_bomb_refused_at_the_alias_that_exceeds_the_limit(tmp_path):
    text = _bomb(9)  # 10^9 leaves if expanded
    path = tmp_path / "bomb.yaml"
    path.write_text(text)
    # the reference: walk the aliases in order with the expanded size of each anchor
    sizes, total, where = {}, 0, None
    for lineno, line in enumerate(text.splitlines(), 1):
        m = re.match(r"  (l\d+): &\1 \[(.*)\]$", line)
        alias_spots = [(mm.start() + 1, mm.group(1)) for mm in re.finditer(r"\*(l\d+)", line)]
        for col, name in alias_spots:
            total += sizes[name]
            if total > MAX_ALIAS_NODES and where is None:
                where = (lineno, col, name)
        if m:
            items = [s.strip() for s in m.group(2).split(",")]
            sizes[m.group(1)] = 1 + sum(sizes[i[1:]] if i.startswith("*") else 1 for i in items)
    assert where is not None and sizes["l8"] > 10**8
    t0 = time.perf_counter()
    with pytest.raises(DiagramError) as info:
        load_marked(path)
    assert time.perf_counter() - t0 < 5.0
    (p,) = info.value.problems
    assert (p.location.file, p.location.line, p.location.col) == (str(path), where[0], where[1])
    assert f"alias '*{where[2]}'" in p.message and f"{MAX_ALIAS_NODES:,}" in p.message


def test_alias_bomb_through_the_cli_is_a_fast_located_refusal(tmp_path):
    path = tmp_path / "bomb.yaml"
    path.write_text(_bomb(9))
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, "-m", "coordsim.cli", "validate", str(path)], capture_output=True,
                          text=True, timeout=120, cwd=ROOT)
    elapsed = time.perf_counter() - t0
    assert proc.returncode == 1, proc.stderr
    assert re.search(re.escape(str(path)) + r":\d+:\d+: alias '\*l\d' takes", proc.stderr)
    assert "internal error" not in proc.stderr and elapsed < 60


def test_aliases_and_merge_keys_below_the_limit_still_work(tmp_path):
    path = tmp_path / "ok.yaml"
    path.write_text(_bomb(4))  # 10^4 leaves: well below the limit
    assert load_marked(path)["description"][0][0][0] == ["x"] * 10
    merged = load_value("{a: &a {k: 1, m: 2}, b: {<<: *a, m: 3}}")
    assert merged["b"] == {"k": 1, "m": 3}


# --------------------------------------------------------------------------- nesting


@pytest.mark.parametrize("kind", ["lists", "mappings"])
@pytest.mark.parametrize("depth", [MAX_DEPTH + 1, 5_000, 20_000])
def test_deep_flow_nesting_refused_where_it_exceeds(tmp_path, kind, depth):
    nest = "[" * depth + "]" * depth if kind == "lists" else "{a: " * depth + "1" + "}" * depth
    text = PI + "x: " + nest + "\n"
    path = tmp_path / "deep.yaml"
    path.write_text(text)
    t0 = time.perf_counter()
    with pytest.raises(DiagramError) as info:
        load_marked(path)
    assert time.perf_counter() - t0 < 2.0
    (p,) = info.value.problems
    opener = "[" if kind == "lists" else "{"
    line = text.count("\n") + 0  # the last line holds x:
    col = len("x: ") + (MAX_DEPTH + 1 if kind == "lists" else MAX_DEPTH * len("{a: ") + 1)
    assert (p.location.line, p.location.col) == (line, col) and text.splitlines()[line - 1][col - 1] == opener
    assert f"more than {MAX_DEPTH}" in p.message


def test_nesting_at_the_limit_is_read():
    value = load_value("[" * MAX_DEPTH + "]" * MAX_DEPTH)
    for _ in range(MAX_DEPTH - 1):
        value = value[0]
    assert value == []


def test_deep_block_nesting_and_quoted_brackets(tmp_path):
    path = tmp_path / "block.yaml"
    path.write_text("x:\n" + "".join(" " * i + "- \n" for i in range(MAX_DEPTH + 50)))
    with pytest.raises(DiagramError, match=f"more than {MAX_DEPTH}") as info:
        load_marked(path)
    assert info.value.problems[0].location.line == MAX_DEPTH + 1
    # brackets inside quoted scalars and comments are text, not nesting
    many = "[" * (MAX_DEPTH * 3)
    assert load_value(f"['{many}', \"{many}\"]  # {many}") == [many, many]


def test_deep_set_value_is_a_string_not_a_crash():
    from coordsim.engine.diagram.reader import parse_overrides
    deep = "[" * 20_000 + "]" * 20_000
    assert parse_overrides([f"pi.kp={deep}"]) == {"pi.kp": deep}


# --------------------------------------------------------------------------- numbers


@pytest.mark.parametrize("old,new,what", [
    ("duration: 31992", "duration: 1e308", "simulation.duration"),
    ("duration: 31992", f"duration: {MAX_TIME * 10:g}", "simulation.duration"),
    ("  seed: 1\n", "  seed: 1\n  dt: 1.0e-300\n", "simulation.dt"),
    ("  seed: 1\n", "  seed: 1\n  max_step: 5e-324\n", "simulation.max_step"),
    ("sample_time: 8.0}", "sample_time: 5e-324}", "sample_time"),
    ("sample_time: 8.0}", f"sample_time: {MIN_TIME / 2:g}}}", "sample_time"),
])
def test_times_out_of_range_are_located_problems(tmp_path, old, new, what):
    text = PI.replace(old, new, 1)
    assert text != PI
    path = tmp_path / "t.yaml"
    path.write_text(text)
    probs = check(path).problems
    assert len(probs) == 1, probs
    p = probs[0]
    token = new.strip().split(": ")[-1].rstrip("}\n")
    line = text.splitlines()[p.location.line - 1]
    assert line[p.location.col - 1:].startswith(token), (line, p.location)
    assert what in p.message and f"between {MIN_TIME:g} s and {MAX_TIME:g} s" in p.message


def test_times_at_the_limits_are_accepted_by_the_reader(tmp_path):
    text = PI.replace("duration: 31992", f"duration: {MAX_TIME:g}")
    path = tmp_path / "long.yaml"
    path.write_text(text)
    msgs = _problems(path)  # 1.25e11 ticks: refused, located, by the memory the logs need
    assert len(msgs) == 1 and "GiB" in msgs[0] and "between" not in msgs[0]


@pytest.mark.parametrize("number,message", [("9" * 5000, "integer too long to read"),
                                            ("1" + "0" * 5000 + ".5", "must be a finite number")])
def test_numbers_with_thousands_of_digits_are_located_problems(tmp_path, number, message):
    text = PI.replace("duration: 31992", f"duration: {number}")
    path = tmp_path / "digits.yaml"
    path.write_text(text)
    probs = check(path).problems
    assert len(probs) == 1 and message in probs[0].message, probs
    assert (probs[0].location.line, probs[0].location.col) == (11, len("  duration: ") + 1)
    assert text.splitlines()[10].startswith("  duration: ")


def test_tick_count_refuses_an_infinite_ratio():
    with pytest.raises(DiagramError, match="not a finite number of ticks"):
        tick_count(1e308, 5e-324)
    assert tick_count(10.0, 0.1) == 101


def test_block_setup_failures_are_located(tmp_path):
    # an empty 'a' (fuzzing found an IndexError) and a delay too large to allocate
    for old, new in [("a: [1.0, -0.45181, -0.47546]", "a: []"), ("delay: 18", "delay: 1e18")]:
        text = PI.replace(old, new)
        assert text != PI
        path = tmp_path / "b.yaml"
        path.write_text(text)
        probs = check(path).problems
        assert probs and all(p.block == "boiler" and p.location.line for p in probs), probs


# --------------------------------------------------------------------------- foreign files


def test_a_sub_diagram_that_is_not_a_diagram_is_not_quoted(tmp_path):
    secret = tmp_path / "secret"
    secret.write_text("".join(f"user{i}:$6$salt$hash{i}secret:19000:0:99999:7:::\n" for i in range(30)))
    path = tmp_path / "d.yaml"
    path.write_text(PI.replace("blocks:\n", f"blocks:\n  inner: {{type: diagram, file: {secret}}}\n", 1))
    probs = check(path).problems
    assert len(probs) == 1, probs
    assert probs[0].location.file == str(secret) and "not a diagram" in probs[0].message
    assert "secret" not in probs[0].message.replace(str(secret), "") and "user" not in probs[0].message


# --------------------------------------------------------------------------- many files


def test_validate_reports_the_next_file_after_an_internal_error(tmp_path):
    """A registered section whose checker has a bug: the first file ends in an internal error,
    the second is still validated and reported."""
    a, b = tmp_path / "a.yaml", tmp_path / "b.yaml"
    a.write_text(PI + "buggy: {}\n")
    b.write_text(PI.replace("name: ch7_thermal_pi", "name: second"))
    script = textwrap.dedent(f"""
        import sys
        from coordsim.engine.diagram.grammar import Section, Value, register_section
        def check(path):
            raise ZeroDivisionError("a bug in the checker")
        register_section(Section("buggy", Value(), check))
        from coordsim import cli
        sys.exit(cli.main(["validate", {str(a)!r}, {str(b)!r}]))
    """)
    proc = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=120, cwd=ROOT)
    assert f"{a}: internal error: ZeroDivisionError" in proc.stderr
    assert f"{b}: ok" in proc.stdout, (proc.stdout, proc.stderr)
    assert proc.returncode == 2


# --------------------------------------------------------------------------- XML


MD = ('<?xml version="1.0" encoding="{enc}"?>{pad}<!DOCTYPE r [<!ENTITY a "aaaa">]>'
      '<fmiModelDescription fmiVersion="2.0">&a;</fmiModelDescription>')


@pytest.mark.parametrize("enc,pad", [("UTF-8", ""), ("UTF-16", ""), ("UTF-16", " " * 10), ("UTF-8", "<!--" + "x" * 5000 + "-->"),
                                     ("UTF-16", "<!--" + "x" * 5000 + "-->")])
def test_doctype_refused_in_any_encoding_and_position(enc, pad):
    data = MD.format(enc=enc, pad=pad).encode(enc.lower().replace("-", ""))
    with pytest.raises(FmuArchiveError, match="DOCTYPE/ENTITY"):
        refuse_dtd(data, "m.fmu")


def test_doctype_in_utf16_refused_by_the_importer(tmp_path):
    from coordsim.blocks.fmu import FmuBlock
    path = tmp_path / "evil.fmu"
    with zipfile.ZipFile(path, "w") as zf:
        zf.writestr("modelDescription.xml", MD.format(enc="UTF-16", pad="").encode("utf-16"))
    with pytest.raises(FmuArchiveError, match="DOCTYPE/ENTITY") as info:
        FmuBlock.from_params("b", {"path": str(path)}, 0.1)
    assert str(path) in str(info.value)


def test_plain_model_description_passes():
    refuse_dtd('<?xml version="1.0" encoding="UTF-16"?><fmiModelDescription fmiVersion="2.0"/>'.encode("utf-16"), "m")
    refuse_dtd(b"<fmiModelDescription fmiVersion='2.0'><!-- <!DOCTYPE in a comment --></fmiModelDescription>", "m")


# --------------------------------------------------------------------------- sweep sizes


def _peak_kib() -> int:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss


def test_huge_grids_are_refused_before_they_are_built():
    before = _peak_kib()
    t0 = time.perf_counter()
    axis = list(range(10_000))
    with pytest.raises(DiagramError, match=f"100,000,000 runs, more than the limit of {sw.MAX_RUNS:,}"):
        sw.grid({"a.k": axis, "b.k": axis})
    with pytest.raises(DiagramError, match="more than the limit"):
        sw.parse_values("0:1:100000000")
    with pytest.raises(DiagramError, match="more than the limit"):
        sw.combine([{"a": i} for i in range(2_000)], [{"b": i} for i in range(2_000)])
    with pytest.raises(DiagramError, match="more than the limit"):
        sw.random_points({"a.k": sw.Distribution("uniform", (0, 1))}, 10**8)
    assert time.perf_counter() - t0 < 2.0
    assert _peak_kib() - before < 100 * 1024  # nothing of the 10^8 points was built
    assert len(sw.grid({"a.k": axis[:1000], "b.k": axis[:1000]})) == sw.MAX_RUNS  # the limit itself is allowed


def test_sweep_refuses_points_times_seeds_over_the_limit(tmp_path):
    path = ROOT / "diagrams" / "ch7_thermal_pi.yaml"
    with pytest.raises(DiagramError, match="the points times the seeds"):
        sw.sweep(path, [{"pi.kp": 1.0}] * 1000, seeds=range(2000), results_dir=tmp_path / "s")
    proc = subprocess.run([sys.executable, "-m", "coordsim.cli", "sweep", str(path), "--seeds", "0:99999999",
                           "-o", str(tmp_path / "s2")], capture_output=True, text=True, timeout=120, cwd=ROOT)
    assert proc.returncode == 1 and "100,000,000 seeds, more than the limit" in proc.stderr


# --------------------------------------------------------------------------- memory


_PEAK = r"""
import resource, sys
from coordsim import cli
rc = cli.main(["run", sys.argv[1], "-o", sys.argv[2], "-q"])
print(rc, resource.getrusage(resource.RUSAGE_SELF).ru_maxrss)
"""


@pytest.mark.slow
def test_the_memory_check_accounts_for_the_peak_of_a_run(tmp_path):
    """The peak memory of a run grows by at most LOG_PEAK_FACTOR times its logged samples (so
    the log check, which assumes that factor, keeps runs within the machine's memory)."""
    import numpy as np
    from coordsim.engine.build import LOG_PEAK_FACTOR

    peaks = {}
    for name, duration in (("short", 800), ("long", 8_000_000)):
        path = tmp_path / f"{name}.yaml"
        path.write_text(re.sub(r"duration: 31992.*", f"duration: {duration}", PI))
        proc = subprocess.run([sys.executable, "-c", _PEAK, str(path), str(tmp_path / name)], capture_output=True,
                              text=True, timeout=600, cwd=ROOT)
        rc, kib = proc.stdout.split()[-2:]
        assert rc == "0", proc.stderr
        peaks[name] = int(kib) * 1024
    with np.load(tmp_path / "long" / "signals.npz") as z:
        logged = sum(z[k].nbytes for k in z.files if k != "t" and z[k].dtype.kind == "f")
    assert logged >= 8 * 4 * 1_000_000  # four signals of 1,000,001 samples
    factor = (peaks["long"] - peaks["short"]) / logged
    assert factor <= LOG_PEAK_FACTOR, factor
