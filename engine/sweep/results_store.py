"""The results folder of a sweep: one Parquet part file per finished batch, combined on read.

Layout of a folder::

    _sweep.json                 what the sweep is (diagram digest, points, seeds) and its columns;
                                ``metrics``: what each metric column holds, as the records of a
                                run's metrics.json without the value (unit, window, element)
    part-<ns>-<tag>.parquet     the rows of one finished batch (written whole, then renamed)

Every row has a ``run_id`` (``"<point index>:<seed>"``), stable across runs of the same sweep,
so a resumed sweep skips the runs already stored and a reader drops any duplicate. A part is
written to a hidden temporary name and renamed into place (``os.replace`` is atomic), so an
interrupted sweep leaves only whole parts. :func:`read_table` combines the parts (a column
missing from a part, e.g. the metrics in a part of failed runs only, is null there). Files
whose names start with ``_`` or ``.`` are ignored by Parquet dataset readers, so
``pyarrow.parquet.read_table(folder)``, pandas or DuckDB (``'folder/*.parquet'``) read the
folder as one table too when its parts share their columns (DuckDB: ``union_by_name``
otherwise).

Columns: ``run_id``, ``index``, the parameters (numbers, booleans and text as such; lists and
mappings as JSON text), ``seed``, the metrics (float64; a non-numeric probe value as text),
``status`` (``ok`` / ``diverged`` / ``error``), ``message``, ``wall_time_s``,
``compile_time_s``, ``diverged_at_s`` and ``worker`` (host:pid that ran it).
"""
from __future__ import annotations

import json
import math
import os
import time
import uuid
import warnings
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from ..errors import DiagramError, Problem, SourceLocation

META_NAME = "_sweep.json"
FORMAT = 1
_WHERE = SourceLocation("sweep results")
FIXED_HEAD = ("run_id", "index")
FIXED_TAIL = ("status", "message", "wall_time_s", "compile_time_s", "diverged_at_s", "worker")
_FLOAT_TAIL = ("wall_time_s", "compile_time_s", "diverged_at_s")


def run_id(index: int, seed: int | None) -> str:
    """The stable id of a run: its point index and seed."""
    return f"{int(index)}:{'-' if seed is None else int(seed)}"


def param_kind(values: Sequence[Any]) -> str:
    """How a parameter column is stored: ``bool``, ``int``, ``float``, ``str`` or ``json``."""
    present = [v for v in values if v is not None]
    if present and all(isinstance(v, bool) for v in present):
        return "bool"
    if present and all(isinstance(v, int) and not isinstance(v, bool) for v in present):
        return "int"
    if present and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in present):
        return "float"
    if present and all(isinstance(v, str) for v in present):
        return "str"
    return "json"


def _arrow_type(kind: str):
    import pyarrow as pa
    return {"bool": pa.bool_(), "int": pa.int64(), "float": pa.float64(), "str": pa.string(),
            "json": pa.string()}[kind]


def _encode_param(value, kind: str):
    if value is None:
        return None
    if kind == "json":
        if hasattr(value, "tolist"):
            value = value.tolist()
        return json.dumps(value, sort_keys=True, default=str)
    if kind == "float":
        return float(value)
    return value


def _is_number(v) -> bool:
    return v is None or (isinstance(v, (int, float)) and not isinstance(v, bool)) or (
        hasattr(v, "dtype") and getattr(v, "shape", None) == () and v.dtype.kind in "fiu")


class ResultsStore:
    """A sweep's results folder (see the module docstring).

    :meth:`open` starts a fresh sweep (removing earlier parts of this folder) or, with
    ``resume``, checks that the folder holds the same sweep and returns the rows already
    stored; :meth:`write` adds one part; :meth:`read_rows` combines the parts."""

    def __init__(self, folder: str | Path):
        self.folder = Path(folder)
        self.meta: dict = {}

    # -- writing ---------------------------------------------------------------------
    def open(self, meta: Mapping[str, Any], resume: bool, overwrite: bool = False) -> list[dict]:
        """Prepare the folder for ``meta`` (with ``fingerprint``, ``params``, ``param_kinds``);
        return the rows already stored when resuming (none otherwise). A fresh sweep into a
        folder holding results is refused unless ``overwrite`` (then they are removed)."""
        self.folder.mkdir(parents=True, exist_ok=True)
        meta_path = self.folder / META_NAME
        old = None
        if meta_path.is_file():
            try:
                old = json.loads(meta_path.read_text())
            except ValueError:
                old = None
        if resume and old is not None:
            if old.get("fingerprint") != meta["fingerprint"]:
                raise DiagramError(Problem(_WHERE, f"--resume: the results folder '{self.folder}' holds another "
                                                   f"sweep (diagram '{old.get('diagram')}', {old.get('total_runs')} "
                                                   f"runs); the diagram, its files, the points or the seeds differ. "
                                                   f"Use another folder, or run without --resume to start over"))
            self.meta = dict(meta)
            self._write_meta()
            return self.read_rows()
        if resume and self.parts():
            raise DiagramError(Problem(_WHERE, f"--resume: '{self.folder}' has part files but no readable "
                                               f"{META_NAME}; cannot tell which sweep they belong to"))
        if self.parts() and not overwrite:
            what = (f"the results of an earlier sweep (diagram '{old.get('diagram')}', "
                    f"{old.get('total_runs')} runs)" if old else "results of an earlier sweep")
            raise DiagramError(Problem(_WHERE, f"the results folder '{self.folder}' holds {what}; "
                                               f"--resume continues it, --overwrite replaces it, "
                                               f"or choose another folder with -o"))
        for p in self.parts():  # a fresh sweep with overwrite: earlier results of this folder go
            p.unlink()
        for p in self.folder.glob(".part-*.tmp"):
            p.unlink()
        self.meta = dict(meta)
        self._write_meta()
        return []

    def update_meta(self, **items) -> None:
        """Add ``items`` to the folder's ``_sweep.json`` (e.g. the metric columns at the end)."""
        self.meta.update(items)
        self._write_meta()

    def _write_meta(self):
        tmp = self.folder / f".{META_NAME}.{uuid.uuid4().hex[:8]}.tmp"
        tmp.write_text(json.dumps({"format": FORMAT, **self.meta}, indent=1, sort_keys=True, default=str) + "\n")
        os.replace(tmp, self.folder / META_NAME)

    def write(self, rows: Sequence[Mapping[str, Any]]) -> Path | None:
        """Write ``rows`` (sweep rows: ``run_id``, ``index``, parameters, ``seed``, values, status ...)
        as one part file; nothing for no rows."""
        import pyarrow.parquet as pq

        if not rows:
            return None
        table = rows_table(rows, self.meta.get("params", []), self.meta.get("param_kinds", {}))
        name = f"part-{time.time_ns():020d}-{uuid.uuid4().hex[:8]}.parquet"
        tmp = self.folder / f".{name}.tmp"
        pq.write_table(table, tmp)
        os.replace(tmp, self.folder / name)
        return self.folder / name

    # -- reading ---------------------------------------------------------------------
    def parts(self) -> list[Path]:
        return sorted(self.folder.glob("part-*.parquet")) if self.folder.is_dir() else []

    def read_table(self):
        """All parts as one :class:`pyarrow.Table`, one row per ``run_id`` (the first stored wins)."""
        return read_table(self.folder)

    def read_rows(self) -> list[dict]:
        return table_rows(self.read_table(), self.meta.get("param_kinds") or _read_meta(self.folder).get("param_kinds", {}))


def rows_table(rows: Sequence[Mapping[str, Any]], params: Sequence[str], kinds: Mapping[str, str]):
    """Sweep rows as a :class:`pyarrow.Table` with the columns of the module docstring."""
    import pyarrow as pa

    fixed = set(FIXED_HEAD) | set(FIXED_TAIL) | set(params) | {"seed"}
    values = list(dict.fromkeys(k for r in rows for k in r if k not in fixed))
    cols, fields = {}, []
    cols["run_id"] = [str(r["run_id"]) for r in rows]
    fields.append(pa.field("run_id", pa.string()))
    cols["index"] = [int(r["index"]) for r in rows]
    fields.append(pa.field("index", pa.int64()))
    for k in params:
        kind = kinds.get(k, "json")
        cols[k] = [_encode_param(r.get(k), kind) for r in rows]
        fields.append(pa.field(k, _arrow_type(kind)))
    cols["seed"] = [None if r.get("seed") is None else int(r["seed"]) for r in rows]
    fields.append(pa.field("seed", pa.int64()))
    for k in values:
        vs = [r.get(k) for r in rows]
        if all(_is_number(v) for v in vs):
            cols[k] = [None if v is None else float(v) for v in vs]
            fields.append(pa.field(k, pa.float64()))
        else:
            cols[k] = [None if v is None else v if isinstance(v, str) else json.dumps(v, default=str) for v in vs]
            fields.append(pa.field(k, pa.string()))
    for k in FIXED_TAIL:
        if k in _FLOAT_TAIL:
            cols[k] = [None if r.get(k) is None else float(r[k]) for r in rows]
            fields.append(pa.field(k, pa.float64()))
        else:
            cols[k] = [None if r.get(k) is None else str(r[k]) for r in rows]
            fields.append(pa.field(k, pa.string()))
    return pa.Table.from_pydict(cols, schema=pa.schema(fields))


def _read_meta(folder: Path) -> dict:
    try:
        return json.loads((Path(folder) / META_NAME).read_text())
    except (OSError, ValueError):
        return {}


def read_table(folder: str | Path):
    """Combine the part files of a results folder into one :class:`pyarrow.Table`.

    Rows are unique by ``run_id`` (a duplicate, which the writer never makes, is dropped) and
    sorted by point index and seed. A part that cannot be read is skipped with a warning (its
    runs count as not done: ``--resume`` runs them again)."""
    import pyarrow as pa
    import pyarrow.compute as pc
    import pyarrow.parquet as pq

    folder = Path(folder)
    tables = []
    for p in sorted(folder.glob("part-*.parquet")) if folder.is_dir() else []:
        try:
            tables.append(pq.read_table(p))
        except Exception as exc:  # noqa: BLE001 - a damaged part: its runs are redone
            warnings.warn(f"skipping unreadable results part {p.name}: {exc}", RuntimeWarning, stacklevel=2)
    if not tables:
        return pa.table({"run_id": pa.array([], pa.string()), "index": pa.array([], pa.int64()),
                         "seed": pa.array([], pa.int64()), "status": pa.array([], pa.string())})
    # a column stored as text in one part and as numbers in another becomes text
    as_text = {f.name for t in tables for f in t.schema if pa.types.is_string(f.type)}
    fixed = []
    for t in tables:
        for name in as_text & set(t.column_names):
            i = t.column_names.index(name)
            if not pa.types.is_string(t.schema.field(i).type):
                t = t.set_column(i, name, pc.cast(t.column(i), pa.string()))
        fixed.append(t)
    table = pa.concat_tables(fixed, promote_options="default")
    ids = table.column("run_id").to_pylist()
    seen, keep = set(), []
    for i, rid in enumerate(ids):
        if rid not in seen:
            seen.add(rid)
            keep.append(i)
    if len(keep) != len(ids):
        table = table.take(pa.array(keep, pa.int64()))
    order = sorted(range(table.num_rows), key=lambda i: (table.column("index")[i].as_py(),
                                                         _seed_key(table.column("seed")[i].as_py())))
    return table.take(pa.array(order, pa.int64()))


def _seed_key(s):
    return -math.inf if s is None else s


def table_rows(table, param_kinds: Mapping[str, str] | None = None) -> list[dict]:
    """Rows of a results table as dicts, parameters stored as JSON decoded again."""
    rows = table.to_pylist()
    json_cols = [k for k, kind in (param_kinds or {}).items() if kind == "json" and k in table.column_names]
    for r in rows:
        for k in json_cols:
            if r[k] is not None:
                r[k] = json.loads(r[k])
    return rows


def read_rows(folder: str | Path) -> list[dict]:
    """The rows of a results folder (see :func:`read_table`) as dicts."""
    return table_rows(read_table(folder), _read_meta(Path(folder)).get("param_kinds", {}))


def folder_status(folder: str | Path) -> dict:
    """``{"total": planned runs, "done": stored runs, "parts": files}`` of a results folder."""
    meta = _read_meta(Path(folder))
    t = read_table(folder)
    return {"total": meta.get("total_runs"), "done": t.num_rows, "parts": len(list(Path(folder).glob("part-*.parquet")))}
