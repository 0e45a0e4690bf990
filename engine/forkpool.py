"""Independent tasks shared among forked worker processes, one per core the process may use.

``coordsim validate`` checks a diagram's sections and reproduction cases this way: each task
builds its own systems, and a forked worker starts with everything the parent has already
loaded and built (modules, blocks, their symbolic functions), so only the task's own work is
done again. A task's result (or the error it raises) must be picklable; a task that fails in
a worker in any other way (an unpicklable error, a worker that dies) is run again in this
process, so its error is raised here as a serial run would raise it.

``COORDSIM_WORKERS`` caps the number of workers (``1``: every task in this process).
"""
from __future__ import annotations

import multiprocessing
import os
import pickle
import queue
import signal
import sys
import threading
from typing import Any, Callable, Sequence

_TASKS: Sequence[Callable[[], Any]] | None = None  # the tasks of the running call: inherited by fork
_IN_WORKER = False


def available_workers() -> int:
    """Cores this process may use, capped by ``COORDSIM_WORKERS`` (a positive integer)."""
    try:
        n = len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        n = os.cpu_count() or 1
    cap = os.environ.get("COORDSIM_WORKERS", "").strip()
    if cap:
        try:
            n = min(n, max(1, int(cap)))
        except ValueError:
            pass  # not a number: no cap
    return max(1, n)


def _can_fork() -> bool:
    return ("fork" in multiprocessing.get_all_start_methods() and not _IN_WORKER
            and not multiprocessing.current_process().daemon
            # forking a process with other threads can copy a lock they hold
            and threading.active_count() == 1 and sys.platform != "darwin")


def _outcome(i: int) -> bytes:
    """Pickled (i, True, result) or (i, False, exception) of task ``i``; (i, False, None) when
    either cannot be pickled (the parent then runs the task itself)."""
    try:
        out = (i, True, _TASKS[i]())
    except Exception as exc:  # noqa: BLE001 - handed to the parent, which raises it
        out = (i, False, exc)
    try:
        return pickle.dumps(out)
    except Exception:  # noqa: BLE001
        return pickle.dumps((i, False, None))


def _worker(todo, done) -> None:
    global _IN_WORKER
    _IN_WORKER = True
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent handles Ctrl-C and stops the workers
    signal.signal(signal.SIGTERM, signal.SIG_DFL)  # stopped by the parent: quietly, not by its handler
    while True:
        i = todo.get()
        if i is None:
            break
        done.put(("start", i))
        done.put(("end", _outcome(i)))


def run_tasks(tasks: Sequence[Callable[[], Any]], workers: int | None = None,
              on_start: Callable[[int], None] | None = None) -> list:
    """``[task() for task in tasks]``, in order, computed by up to ``workers`` (default
    :func:`available_workers`) forked processes; in this process when there is one task, one
    worker, no ``fork`` start method, other threads running, or when called from a worker.
    The first task (in order) that raised has its exception raised here. ``on_start(i)`` is
    called in this process when task ``i`` starts (for progress lines)."""
    global _TASKS
    n = min(len(tasks), workers or available_workers())
    if n < 2 or not _can_fork():
        out = []
        for i, task in enumerate(tasks):
            if on_start:
                on_start(i)
            out.append(task())
        return out
    ctx = multiprocessing.get_context("fork")
    todo, done = ctx.Queue(), ctx.Queue()
    for i in range(len(tasks)):
        todo.put(i)
    for _ in range(n):
        todo.put(None)
    outcomes: dict[int, tuple[bool, Any]] = {}
    started: set[int] = set()
    _TASKS = tasks
    procs = [ctx.Process(target=_worker, args=(todo, done), daemon=True) for _ in range(n)]
    try:
        for p in procs:
            p.start()
        while len(outcomes) < len(tasks):
            try:
                kind, what = done.get(timeout=0.2)
            except queue.Empty:
                if not any(p.is_alive() for p in procs):
                    break  # every worker ended (one may have died): the rest run here
                continue
            if kind == "start":
                started.add(what)
                if on_start:
                    on_start(what)
            else:
                i, ok, value = pickle.loads(what)
                outcomes[i] = (ok, value)
        for p in procs:
            p.join(timeout=5)
    finally:
        _TASKS = None
        stopped = False
        for p in procs:
            if p.is_alive():
                p.terminate()
                p.join()
                stopped = True
        if stopped:  # task numbers nobody will read must not hold up the feeder thread
            todo.cancel_join_thread()
        todo.close()
        todo.join_thread()  # its feeder thread ends: a later call may fork again
        done.close()
    results = []
    for i, task in enumerate(tasks):
        ok, value = outcomes.get(i, (False, None))
        if ok:
            results.append(value)
        elif value is None:
            if on_start and i not in started:
                on_start(i)
            results.append(task())  # run here: raises (or returns) as a serial run would
        else:
            raise value
    return results
