"""Integers that give sizes are capped by their declaration (``Param(maximum=...)``): a huge
value of a tap count, a node count, an order, a delay in samples, a port size or an unrolled
iteration count is refused by ``validate`` where it is written, at once, before anything is
built from it (a huge ``taps_e`` used to make ``validate`` build a symbolic tick for minutes)."""
from __future__ import annotations

import re
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from coordsim.engine.block import Param
from coordsim.engine.build import REGISTRY
from coordsim.engine.errors import ParameterError

ROOT = Path(__file__).resolve().parents[2]

# integers that give no size: seeds of random generators, a period in hits, a count of lost
# outputs compared at run time, the derivative order of an expression source (0, 1 or 2, checked
# by its setup); and those restricted to a few choices (signs, branches)
NOT_SIZES = {"seed", "nn_seed", "update_every", "loss_count", "derivatives"}


def _int_params():
    import coordsim.blocks  # noqa: F401  (registers the bundled block types)

    for type_name, cls in sorted(REGISTRY.items()):
        for p in cls.PARAMS:
            yield type_name, p


def test_every_size_giving_integer_declares_a_maximum():
    uncapped = [f"{t}.{p.name}" for t, p in _int_params()
                if p.kind == "int" and p.maximum is None and p.choices is None and p.name not in NOT_SIZES]
    assert uncapped == [], "integer parameters without a maximum (a size without a cap?): " + ", ".join(uncapped)
    # the sizes inside lists and mappings too: a mux's, a demux's, a python block's ports
    for t, name in [("mux", "sizes"), ("demux", "sizes"), ("python", "inputs"), ("python", "outputs"),
                    ("ode", "inputs")]:
        (p,) = [p for p in REGISTRY[t].PARAMS if p.name == name]
        assert p.maximum is not None, f"{t}.{name}"


def test_the_cap_is_inclusive_and_one_more_is_refused():
    capped = [(t, p) for t, p in _int_params() if p.kind == "int" and p.maximum is not None]
    assert len(capped) > 30
    for t, p in capped:
        cap = int(p.maximum)
        assert p.coerce(cap) == cap, (t, p.name)
        with pytest.raises(ParameterError, match=rf"parameter '{p.name}' must be <= {cap}, got {cap + 1}"):
            p.coerce(cap + 1)


def test_the_length_of_a_linear_model_is_capped():
    import coordsim.blocks  # noqa: F401

    from coordsim.engine.block import MAX_LINEAR_ORDER

    for t, name in [("transfer_function", "den"), ("transfer_function", "num"), ("discrete_tf", "den"),
                    ("armax", "a"), ("armax", "b")]:
        (p,) = [p for p in REGISTRY[t].PARAMS if p.name == name]
        assert len(p.coerce([1.0] * (MAX_LINEAR_ORDER + 1))) == MAX_LINEAR_ORDER + 1
        with pytest.raises(ParameterError, match=rf"at most {MAX_LINEAR_ORDER + 1} elements, got {MAX_LINEAR_ORDER + 2}"):
            p.coerce([1.0] * (MAX_LINEAR_ORDER + 2))
    for t in ("state_space", "discrete_ss"):
        (a,) = [p for p in REGISTRY[t].PARAMS if p.name == "A"]
        assert a.coerce([[0.0] * MAX_LINEAR_ORDER] * 2).shape == (2, MAX_LINEAR_ORDER)
        with pytest.raises(ParameterError, match=f"at most {MAX_LINEAR_ORDER} elements along each dimension, "
                                                 f"got 1x{MAX_LINEAR_ORDER + 1}"):
            a.coerce([[0.0] * (MAX_LINEAR_ORDER + 1)])


def test_a_size_inside_a_list_or_mapping_is_capped():
    p = Param("sizes", "any", maximum=10)
    assert p.coerce([2, 10, {"a": 3}]) == [2, 10, {"a": 3}]
    assert p.coerce({"names": ["x", "y"], "flag": True}) == {"names": ["x", "y"], "flag": True}
    for bad in (11, [1, [2, 11]], {"u": 1, "v": 1e9}):
        with pytest.raises(ParameterError, match="every size must be <= 10, got"):
            p.coerce(bad)


HUGE = 10 ** 9
DIAGRAM = f"""
simulation: {{duration: 1.0}}
blocks:
  nn: {{type: nn_controller, sample_time: 1.0, u_min: -1.0, u_max: 1.0, taps_e: {HUGE}}}
  plant: {{type: armax, sample_time: 1.0, a: [1.0, -0.5], b: [1.0], delay: {HUGE}}}
  hold: {{type: delay, sample_time: 1.0, n: {HUGE}}}
  k: {{type: gain, k: 2.0, size: {HUGE}}}
  stp: {{type: self_tuning_predictor, sample_time: 1.0, na: {HUGE}}}
  pred: {{type: nn_predictor, sample_time: 1.0, u_size: 1, y_size: 1, u_min: -1.0, u_max: 1.0, y_min: -1.0,
          y_max: 1.0, hidden: {HUGE}}}
  search: {{type: kbc, sample_time: 1.0, a0: -1.0, b0: 1.0, epsilon: 0.1, delta: 0.01, max_iter: {HUGE}}}
  arms: {{type: kbc_multi, sample_time: 0.01, max_rounds: {HUGE}}}
  net: {{type: nnbc, sample_time: 0.01, hidden_size: {HUGE}}}
  split: {{type: demux, sizes: {HUGE}}}
  user: {{type: python, sample_time: 1.0, module: user.py, outputs_fn: out, outputs: {{y: {HUGE}}}}}
  tf: {{type: transfer_function, num: [1.0], den: {[1.0] + [0.001] * 10_000}}}
"""
EXPECTED = [("nn", "taps_e"), ("plant", "delay"), ("hold", "n"), ("k", "size"), ("stp", "na"), ("pred", "hidden"),
            ("search", "max_iter"), ("arms", "max_rounds"), ("net", "hidden_size"), ("split", "sizes"),
            ("user", "outputs")]


def test_validate_refuses_huge_sizes_at_once_each_located(tmp_path):
    path = tmp_path / "huge.yaml"
    path.write_text(textwrap.dedent(DIAGRAM))
    (tmp_path / "user.py").write_text("def out(t, z, u):\n    return {'y': 0.0}\n")
    lines = path.read_text().splitlines()
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, str(ROOT / "cli.py"), "validate", str(path)], capture_output=True,
                          text=True, timeout=120)
    took = time.perf_counter() - t0
    print(f"validate of {len(EXPECTED)} blocks with a size of {HUGE}: {took:.2f} s")
    assert proc.returncode == 1, proc.stderr
    err = proc.stderr
    assert "Traceback" not in err
    for block, param in EXPECTED:
        m = re.search(rf"huge\.yaml:(\d+):(\d+): block '{block}': parameter '{param}'(: every size)? must be <= "
                      rf"[0-9]+, got {HUGE}", err)
        assert m, (block, param, err)
        line = lines[int(m.group(1)) - 1]
        assert f"{param}:" in line[int(m.group(2)) - 1:], (block, param, line)  # located at the parameter
    # a transfer function of order 10,000 (its dense 10^4 x 10^4 state matrix took gigabytes and
    # aborted validate in CasADi) is refused by the length of its coefficients
    assert re.search(r"huge\.yaml:\d+:\d+: block 'tf': parameter 'den' may have at most 1001 elements, got 10001",
                     err), err
    assert took < 60, took  # refused before anything is built (the bound is loose: the machine is shared)


def test_blocks_command_shows_the_caps():
    proc = subprocess.run([sys.executable, str(ROOT / "cli.py"), "blocks", "nn_controller"], capture_output=True,
                          text=True, timeout=60)
    assert proc.returncode == 0, proc.stderr
    (cls,) = [c for t, c in REGISTRY.items() if t == "nn_controller"]
    (taps,) = [p for p in cls.PARAMS if p.name == "taps_e"]
    line = next(l for l in proc.stdout.splitlines() if l.strip().startswith("taps_e "))
    assert f">= {taps.minimum:g}, <= {taps.maximum:g}" in line, line
