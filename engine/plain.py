"""Plain Python values from what the engine holds (numpy arrays, marked YAML nodes)."""
from __future__ import annotations

import numpy as np


def to_plain(obj, json_safe: bool = False):
    """Recursively: mappings -> dict (keys as str), sequences -> list, numpy arrays/scalars ->
    lists/Python numbers; ``json_safe`` turns NaN into None (JSON null) and +-inf into the
    strings "inf" / "-inf" (JSON has no infinity). Marked YAML nodes
    (``MarkedDict``/``MarkedList``) become plain dicts/lists, dropping their source locations."""
    if isinstance(obj, dict):
        return {str(k): to_plain(v, json_safe) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [to_plain(v, json_safe) for v in obj]
    if isinstance(obj, np.ndarray):
        return to_plain(obj.tolist(), json_safe)
    if isinstance(obj, (np.floating, np.integer, np.bool_)):
        obj = obj.item()
    if json_safe and isinstance(obj, float) and not np.isfinite(obj):
        return None if np.isnan(obj) else str(obj)
    return obj
