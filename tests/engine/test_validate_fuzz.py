"""Fuzzing `coordsim validate` over mutated bundled diagrams: it answers every file with exit
code 0 (valid) or 1 (problems, located), never an internal error or a traceback.

The mutants are drawn from a fixed seed (the same files on every run) by byte-level and
structure-level mutations of the cheap bundled diagrams: truncations, deleted and duplicated
lines (duplicate keys), odd unicode and bytes, numbers at the limits of float64 and beyond,
integers of blocks (sizes, taps, orders, delays) grown huge, deep nesting, alias bombs, swapped
value types, dropped and renamed keys. They are validated
by one child process (``coordsim.cli.main(["validate", file])`` per mutant, the CLI's own exit
code) under a memory limit and a time limit, so a hang, a crash or a memory blow-up of one
mutant is a failure that names it rather than a stuck test run.
"""
from __future__ import annotations

import json
import random
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

ROOT = Path(__file__).resolve().parents[2]
DIAGRAMS = ROOT / "diagrams"
CHEAP = ["ch7_thermal_pi.yaml", "ch3_robot_computed_torque.yaml", "ch8_monte_carlo.yaml",
         "ch7_thermal_nn.yaml", "ch4_predictor_linear.yaml", "examples/pi_first_order.yaml",
         "examples/multirate.yaml", "examples/subdiagram.yaml", "examples/noisy_armax.yaml",
         "examples/pendulum_ode.yaml"]
SEED = 20261218
N_MUTANTS = 160
CHILD_MEMORY = 3 << 30  # bytes of address space the validating child may take
CHILD_SECONDS = 240  # for all mutants together (they take ~10-30 s on a loaded 2-core machine)
MUTANT_SECONDS = 60  # for one mutant (the slowest bundled diagram here validates in ~1 s)

ODD_NUMBERS = ["1e308", "-1e308", "1.7976931348623157e308", "5e-324", "-5e-324", "1e999", ".nan", ".inf",
               "-.inf", "99999999999999999999999999", "-99999999999999999999", "0x7fffffffffffffff", "1_000",
               "0", "-0.0", "2147483648", "1e-320", "4294967296.5", "9" * 5000, "1" + "0" * 400 + ".5"]
ODD_TEXT = ["\u200b", "\u202e", "\ufeff", "\u0000", "\t", "é", "日本", "\U0001f600", "\u2028", "\x85", "\\",
            "'", '"', ":", "- ", "{", "]", "&a", "*a", "!!python/object:os.system", "<<: *x", "? ", "|", "%YAML 1.1"]
BIG_SIZES = [3_000, 30_000, 100_000, 10**6, 10**9, 2**63]  # the caps of sizes: engine/block.py
ODD_VALUES = [1e308, -1e308, 5e-324, float("inf"), float("nan"), 10**30, -(10**30), 2**63, "", "\u202e", "x" * 1000,
              [], {}, None, True, [[[]]], {"": None}, [1e308] * 3, -0.0, "$nope", "1e5", 12.5]


def _numbers(text: str) -> list[tuple[int, int]]:
    import re
    return [m.span() for m in re.finditer(r"(?<![\w.$])-?\d+(?:\.\d+)?(?:[eE][-+]?\d+)?(?![\w.])", text)]


def _nodes(value, path=()):
    """Every (path, value) of a plain YAML tree."""
    yield path, value
    if isinstance(value, dict):
        for k, v in value.items():
            yield from _nodes(v, path + (k,))
    elif isinstance(value, list):
        for i, v in enumerate(value):
            yield from _nodes(v, path + (i,))


def _set(tree, path, value):
    for p in path[:-1]:
        tree = tree[p]
    tree[path[-1]] = value


def _swap_type(v, rng):
    if isinstance(v, dict):
        return rng.choice([list(v.values()), list(v), str(v), None, 3])
    if isinstance(v, list):
        return rng.choice([{str(i): x for i, x in enumerate(v)}, "list", 0, v * 40 if len(v) < 50 else v[:1]])
    if isinstance(v, str):
        return rng.choice([[v], {v: v}, 1, None, v * 200])
    return rng.choice([[v], {"v": v}, str(v), None, [v, v]])


def _structural(text: str, rng: random.Random) -> str | None:
    try:
        tree = yaml.safe_load(text)
    except yaml.YAMLError:
        return None
    if not isinstance(tree, dict):
        return None
    nodes = list(_nodes(tree))[1:]
    path, value = rng.choice(nodes)
    kind = rng.randrange(5)
    sizes = [(p, v) for p, v in nodes if len(p) == 3 and p[0] == "blocks" and type(v) is int and v >= 0]
    if kind == 4 and sizes:  # an integer of a block (a size, a tap count, an order, a delay) grown huge
        path, _ = rng.choice(sizes)
        _set(tree, path, rng.choice(BIG_SIZES))
    elif kind == 4:
        return None
    elif kind == 0:
        _set(tree, path, _swap_type(value, rng))
    elif kind == 1:
        _set(tree, path, rng.choice(ODD_VALUES))
    elif kind == 2:  # drop a key
        parent = tree
        for p in path[:-1]:
            parent = parent[p]
        del parent[path[-1]]
    else:  # rename a key oddly
        parent = tree
        for p in path[:-1]:
            parent = parent[p]
        if isinstance(parent, dict):
            parent[rng.choice(ODD_TEXT) + str(path[-1])] = parent.pop(path[-1])
        else:
            parent[path[-1]] = {rng.choice(ODD_TEXT): value}
    return yaml.safe_dump(tree, allow_unicode=rng.random() < 0.5, sort_keys=False)


def _textual(text: str, rng: random.Random) -> bytes:
    lines = text.splitlines(keepends=True)
    kind = rng.randrange(9)
    if kind == 0:  # truncated
        return text.encode()[:rng.randrange(len(text))]
    if kind == 1:  # a line dropped
        del lines[rng.randrange(len(lines))]
    elif kind == 2:  # a line duplicated: duplicate keys, doubled items
        i = rng.randrange(len(lines))
        lines.insert(i, lines[i])
    elif kind == 3:  # odd unicode or syntax characters inserted
        i = rng.randrange(len(text))
        return (text[:i] + rng.choice(ODD_TEXT) + text[i:]).encode("utf-8", "surrogatepass")
    elif kind == 4:  # a number at (or beyond) the limits of float64
        spans = _numbers(text)
        if spans:
            a, b = rng.choice(spans)
            return (text[:a] + rng.choice(ODD_NUMBERS) + text[b:]).encode()
    elif kind == 5:  # deep nesting
        depth = rng.choice([150, 2000, 20000])
        nest = "[" * depth + "]" * depth if rng.random() < 0.5 else "{a: " * depth + "1" + "}" * depth
        return (text + f"\nparameters: {{deep: {nest}}}\n").encode()
    elif kind == 6:  # an alias bomb into the parameters or a description
        levels = rng.choice([4, 7, 9])
        bomb = ["parameters:", "  l0: &l0 [x, x, x, x, x, x, x, x, x, x]"]
        bomb += [f"  l{i}: &l{i} [" + ", ".join([f"*l{i - 1}"] * 10) + "]" for i in range(1, levels)]
        body = [ln for ln in lines if not ln.startswith(("parameters:", "description:"))]
        return ("\n".join(bomb) + f"\ndescription: *l{levels - 1}\n" + "".join(body)).encode()
    elif kind == 7:  # random bytes, invalid UTF-8 included
        i = rng.randrange(len(text))
        return text.encode()[:i] + bytes(rng.randrange(256) for _ in range(rng.randint(1, 8))) + text.encode()[i:]
    else:  # two characters swapped
        i = rng.randrange(len(text) - 1)
        return (text[:i] + text[i + 1] + text[i] + text[i + 2:]).encode()
    return "".join(lines).encode()


def mutants(tree: Path, n: int = N_MUTANTS, seed: int = SEED) -> list[Path]:
    """``n`` mutated copies of the cheap diagrams, written beside them in ``tree`` (so relative
    sub-diagram and module files resolve), drawn from ``seed``."""
    rng = random.Random(seed)
    out = []
    while len(out) < n:
        name = rng.choice(CHEAP)
        text = (DIAGRAMS / name).read_text(encoding="utf-8")
        data = None
        if rng.random() < 0.35:
            s = _structural(text, rng)
            data = s.encode() if s is not None else None
        if data is None:
            data = _textual(text, rng)
        path = (tree / name).with_name(f"fuzz_{len(out):03d}_{Path(name).name}")
        path.write_bytes(data)
        out.append(path)
    return out


_CHILD = r"""
import contextlib, io, json, resource, sys
resource.setrlimit(resource.RLIMIT_AS, (int(sys.argv[2]), int(sys.argv[2])))
from coordsim import cli
for path in open(sys.argv[1]).read().split("\n"):
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            rc = cli.main(["validate", path])
        except BaseException as exc:  # cli.main should catch everything; record what it let out
            rc = f"escaped {type(exc).__name__}: {exc}"
    print(json.dumps({"path": path, "rc": rc, "stderr": err.getvalue()[-3000:]}), flush=True)
"""


def run_validate(paths: list[Path], tmp: Path) -> list[dict]:
    """Validate ``paths`` in one child process; fail naming the mutant at which the child died,
    hung for more than MUTANT_SECONDS or the whole exceeded CHILD_SECONDS."""
    import selectors
    import time

    listing = tmp / "mutants.txt"
    listing.write_text("\n".join(str(p) for p in paths))
    proc = subprocess.Popen([sys.executable, "-c", _CHILD, str(listing), str(CHILD_MEMORY)], cwd=ROOT,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    rows, start = [], time.monotonic()
    sel = selectors.DefaultSelector()
    sel.register(proc.stdout, selectors.EVENT_READ)
    try:
        while len(rows) < len(paths):
            left = min(MUTANT_SECONDS, CHILD_SECONDS - (time.monotonic() - start))
            if left <= 0 or not sel.select(timeout=left):
                pytest.fail(f"validate took more than {MUTANT_SECONDS} s on {paths[len(rows)]} "
                            f"(or all mutants more than {CHILD_SECONDS} s)")
            line = proc.stdout.readline()
            if not line:
                proc.wait(timeout=30)
                pytest.fail(f"the validating child died at {paths[len(rows)]} (exit {proc.returncode}):\n"
                            f"{proc.stderr.read()[-3000:]}")
            if line.startswith("{"):
                rows.append(json.loads(line))
    finally:
        if proc.poll() is None:
            proc.kill()
        proc.wait()
        sel.close()
    return rows


@pytest.fixture(scope="module")
def tree(tmp_path_factory):
    dst = tmp_path_factory.mktemp("fuzz") / "diagrams"
    shutil.copytree(DIAGRAMS, dst)
    return dst


def test_mutants_are_reproducible(tree, tmp_path):
    a = [p.read_bytes() for p in mutants(tree, 20)]
    b = [p.read_bytes() for p in mutants(tree, 20)]
    assert a == b
    assert len(set(a)) == 20  # twenty different files


def test_validate_answers_every_mutant_with_0_or_1(tree, tmp_path):
    paths = mutants(tree)
    rows = run_validate(paths, tmp_path)
    bad = [r for r in rows if r["rc"] not in (0, 1) or "internal error" in r["stderr"]
           or "Traceback" in r["stderr"]]
    assert not bad, "\n\n".join(f"{r['path']}: exit {r['rc']}\n{r['stderr']}" for r in bad[:5])
    # the mutants exercise both answers: most are refused, some still pass
    codes = [r["rc"] for r in rows]
    assert codes.count(1) > len(rows) // 2 and codes.count(0) >= 1
    # every refusal is located in a file (file:line:col or the file named)
    for r in rows:
        if r["rc"] == 1:
            assert "fuzz_" in r["stderr"] or ".yaml" in r["stderr"], r
