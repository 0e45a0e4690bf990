"""The diagram as it was run (flattened, overrides applied), as YAML, with the versions used."""
from __future__ import annotations

import yaml

from ..plain import to_plain as _plain


def diagram_dict(d) -> dict:
    """The flattened diagram as a mapping that loads back to the same diagram: block names keep
    their ``sub/`` prefixes (allowed by the ``coordsim: {flattened: true}`` marker) and file
    parameters are written as absolute paths."""
    from ..block import REGISTRY
    from ..build import resolve_path

    out = {"coordsim": {"flattened": True}, "name": d.name}
    if d.parameters:
        out["parameters"] = _plain(d.parameters)
    if d.description:
        out["description"] = d.description
    if d.sim is not None:
        s = d.sim
        out["simulation"] = {k: getattr(s, k) for k in ("duration", "dt", "solver", "max_step", "seed",
                                                        "divergence_bound", "jit", "chunk")
                             if getattr(s, k) is not None}
    blocks = {}
    for b in d.blocks:
        body = {"type": b.type}
        if b.sample_time is not None:
            body["sample_time"] = b.sample_time
        params = dict(b.params)
        cls = REGISTRY.get(b.type)
        for p in cls.PARAMS if cls is not None else ():  # None: a sub-diagram or an unknown type
            if p.kind == "path" and isinstance(params.get(p.name), str):
                params[p.name] = resolve_path(params[p.name], b)
        body.update(_plain(params))
        blocks[b.name] = body
    out["blocks"] = blocks
    out["connections"] = [str(c) for c in d.connections]
    if d.log is not None:
        out["log"] = [str(r) for r in d.log]
    if d.metrics:
        out["metrics"] = [{"name": m.name, "kind": m.kind, "signal": str(m.signal),
                           **({"reference": str(m.reference)} if m.reference else {}),
                           "windows": [list(w) for w in m.windows if w != (None, None)] or None,
                           "unit": m.unit, **({"sample_time": m.sample_time} if m.sample_time else {}),
                           **{k: list(v) if isinstance(v, tuple) else v for k, v in m.params}}
                          for m in d.metrics]
        for m in out["metrics"]:
            if m["windows"] is None:
                del m["windows"]
    return out


def resolved_yaml(d, versions: dict | None = None) -> str:
    head = f"# resolved from {d.path}\n"
    if versions:
        head += "# versions: " + ", ".join(f"{k} {v}" for k, v in versions.items()) + "\n"
    return head + yaml.safe_dump(diagram_dict(d), sort_keys=False, default_flow_style=None, width=100)
