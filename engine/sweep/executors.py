"""Where the work of a sweep runs: the :class:`Executor` protocol and the in-process and
local-process executors (:class:`~.dask_executor.DaskExecutor` is the Dask one)."""
from __future__ import annotations

import abc
import os
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from typing import Any

@dataclass
class Completed:
    """One finished item of :meth:`Executor.map`: its position, and its result or the error."""

    index: int
    result: Any = None
    error: BaseException | None = None


class Executor(abc.ABC):
    """Where the work of a sweep runs. Implementations: :class:`InlineExecutor`,
    :class:`ProcessExecutor` and :class:`~.dask_executor.DaskExecutor` (a Dask cluster).

    ``fn`` and the items must be picklable for executors outside this process (``fn`` is a
    module-level function such as :func:`run_batch`). ``workers`` is the parallelism the
    caller may plan for.
    """

    workers: int = 1

    @abc.abstractmethod
    def map(self, fn: Callable[[Any], Any], items: Sequence[Any]) -> Iterator[Completed]:
        """Apply ``fn`` to every item and yield a :class:`Completed` as each finishes, in any
        order. An exception of ``fn`` or of the transport (a lost worker) comes back in
        ``Completed.error``; it is never raised, so one failure does not stop the others."""

    def close(self) -> None:
        """Release workers (idempotent)."""

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


class InlineExecutor(Executor):
    """Runs every item in this process, one after the other."""

    workers = 1

    def map(self, fn, items):
        for i, item in enumerate(items):
            try:
                yield Completed(i, fn(item))
            except Exception as exc:  # noqa: BLE001 - a failed run becomes a row; the sweep goes on
                yield Completed(i, error=exc)


def _openmp_loaded() -> bool:
    """Whether this process has loaded GNU OpenMP (a native batch library): its thread pool does
    not survive ``fork``, and a forked child entering a parallel region would hang."""
    try:
        with open("/proc/self/maps") as fh:
            return "libgomp" in fh.read()
    except OSError:
        return False


class ProcessExecutor(Executor):
    """Runs items in ``workers`` local processes (:class:`concurrent.futures.ProcessPoolExecutor`).

    ``start_method``: default ``fork`` where available (workers inherit the loaded modules and
    need no ``if __name__ == "__main__"`` guard in the calling script), else ``spawn``; but
    ``forkserver`` when this process has loaded OpenMP by then (batched runs in this process
    before the pool starts), since a forked copy of an OpenMP runtime hangs. The pool starts
    on the first :meth:`map` and is reused until :meth:`close`."""

    def __init__(self, workers: int | None = None, start_method: str | None = None):
        self.workers = max(1, int(workers or os.cpu_count() or 1))
        self.start_method = start_method
        self._pool = None

    def _method(self) -> str:
        import multiprocessing
        methods = multiprocessing.get_all_start_methods()
        if self.start_method is not None:
            return self.start_method
        if "fork" in methods and not _openmp_loaded():
            return "fork"
        return "forkserver" if "forkserver" in methods else "spawn"

    def _ensure(self):
        if self._pool is None:
            import multiprocessing
            from concurrent.futures import ProcessPoolExecutor
            self._pool = ProcessPoolExecutor(self.workers, mp_context=multiprocessing.get_context(self._method()))
        return self._pool

    def map(self, fn, items):
        from concurrent.futures import as_completed
        from concurrent.futures.process import BrokenProcessPool

        pool = self._ensure()
        futures = {}
        for i, item in enumerate(items):
            futures[pool.submit(fn, item)] = i
        for fut in as_completed(futures):
            i = futures[fut]
            try:
                yield Completed(i, fut.result())
            except BrokenProcessPool as exc:
                self._pool = None  # a worker died: the pool is unusable; the next map starts a new one
                yield Completed(i, error=exc)
            except Exception as exc:  # noqa: BLE001 - a failed run becomes a row; the sweep goes on
                yield Completed(i, error=exc)

    def close(self):
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None
