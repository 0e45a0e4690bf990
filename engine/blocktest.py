"""Helpers for testing a block on its own, without a diagram: build it from parameters and
evaluate its outputs on numbers (``ca.DM``) or through a ``ca.Function`` of ``SX`` symbols
(which proves the block is symbolic). Useful for the built-in blocks and for users' own."""
from __future__ import annotations

import casadi as ca
import numpy as np

from .block import REGISTRY, Context
from .plugins import load_plugins

load_plugins()


def make(type_: str, sample_time: float | None = None, **params):
    """A block of type ``type_`` named 'b', validated like a diagram would."""
    return REGISTRY[type_].from_params("b", params, sample_time)


def evaluate(block, t=0.0, u=None, w=None, symbolic=False):
    """Outputs of ``block`` at time t, as {port: 1-D array}; on ca.DM numbers, or through a
    ca.Function of SX symbols when ``symbolic``. Checks every port has its declared size."""
    u = {k: np.atleast_1d(np.asarray(v, dtype=float)) for k, v in (u or {}).items()}
    w = np.zeros(block.n_noise) if w is None else np.atleast_1d(np.asarray(w, dtype=float))
    if symbolic:
        ts, ks = ca.SX.sym("t"), ca.SX.sym("k")
        us = {p.name: ca.SX.sym(p.name, p.size) for p in block.input_ports()}
        ws = ca.SX.sym("w", block.n_noise)
        ctx = Context(ts, ks, ca.SX.sym("x", block.n_cstate), ca.SX.sym("z", block.n_dstate), us, ws,
                      block.sample_time)
        out = block.outputs(ctx)
        names = list(out)
        f = ca.Function("f", [ts, ks, *us.values(), ws], [out[n] for n in names])
        if not f.is_a("SXFunction"):
            raise AssertionError("the block's outputs are not a pure SX expression")
        res = f.call([t, 0, *[u[n] for n in us], w])
        out = dict(zip(names, res))
    else:
        ctx = Context(ca.DM(t), ca.DM(0), ca.DM.zeros(block.n_cstate), ca.DM.zeros(block.n_dstate),
                      {k: ca.DM(v) for k, v in u.items()}, ca.DM(w), block.sample_time)
        out = block.outputs(ctx)
    ports = {p.name: p.size for p in block.output_ports()}
    if set(out) != set(ports):
        raise AssertionError(f"outputs {sorted(out)} differ from the declared ports {sorted(ports)}")
    result = {}
    for name, value in out.items():
        value = ca.DM(value)
        if value.shape != (ports[name], 1):
            raise AssertionError(f"output {name!r} has shape {value.shape}, declared ({ports[name]}, 1)")
        result[name] = np.array(value, dtype=float).ravel()
    return result
