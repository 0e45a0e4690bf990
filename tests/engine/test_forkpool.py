"""Tasks shared among forked workers (engine/forkpool.py): the results of a serial run, in
order; errors raised as a serial run raises them; a worker that dies costs nothing but time."""
from __future__ import annotations

import functools
import os
import subprocess
import sys
import textwrap
import threading

import pytest

from coordsim.engine import forkpool
from coordsim.engine.forkpool import run_tasks

pytestmark = pytest.mark.skipif(not forkpool._can_fork(), reason="no fork start method here")


def square(i):
    return i * i, os.getpid()


def test_one_task_or_one_worker_runs_here():
    assert run_tasks([functools.partial(square, 3)])[0][1] == os.getpid()
    assert {pid for _, pid in run_tasks([functools.partial(square, i) for i in range(3)], workers=1)} == {os.getpid()}


def test_the_worker_count_can_be_capped(monkeypatch):
    monkeypatch.setenv("COORDSIM_WORKERS", "1")
    assert forkpool.available_workers() == 1
    assert {pid for _, pid in run_tasks([functools.partial(square, i) for i in range(3)])} == {os.getpid()}


def test_another_thread_keeps_the_tasks_here():
    stop = threading.Event()
    t = threading.Thread(target=stop.wait)
    t.start()
    try:
        assert {pid for _, pid in run_tasks([functools.partial(square, i) for i in range(3)], workers=2)} \
            == {os.getpid()}
    finally:
        stop.set()
        t.join()


# In a new interpreter: a test process may hold threads another test left running (then the
# tasks run here, by design), so the workers are checked where nothing else runs.
FORKED = textwrap.dedent("""
    import functools, os, threading
    from coordsim.engine import forkpool
    from coordsim.engine.errors import DiagramError, Problem, SourceLocation
    from coordsim.engine.forkpool import run_tasks

    def square(i):
        return i * i, os.getpid()

    out = run_tasks([functools.partial(square, i) for i in range(7)], workers=2)
    assert [v for v, _ in out] == [i * i for i in range(7)], out
    assert os.getpid() not in {pid for _, pid in out}, "computed in other processes"

    def bad_diagram(i):
        if i == 2:
            raise DiagramError(Problem(SourceLocation("d.yaml", 4, 3), f"task {i} is wrong", "blk"))
        return i
    try:
        run_tasks([functools.partial(bad_diagram, i) for i in range(4)], workers=2)
        raise AssertionError("no error")
    except DiagramError as exc:
        (p,) = exc.problems
        assert (p.location.file, p.location.line, p.message, p.block) == ("d.yaml", 4, "task 2 is wrong", "blk")

    class Unpicklable(Exception):
        def __reduce__(self):
            raise TypeError("cannot pickle")
    ran_here = []
    def raise_unpicklable():
        if not forkpool._IN_WORKER:
            ran_here.append(os.getpid())
        raise Unpicklable("unpicklable")
    try:
        run_tasks([functools.partial(square, 1), raise_unpicklable], workers=2)
        raise AssertionError("no error")
    except Unpicklable:
        assert ran_here == [os.getpid()], "raised by running the task here"

    def die_in_worker(i):
        if forkpool._IN_WORKER and i == 1:
            os._exit(3)  # as a segfault would end the worker
        return i, forkpool._IN_WORKER
    out = run_tasks([functools.partial(die_in_worker, i) for i in range(4)], workers=2)
    assert [v for v, _ in out] == [0, 1, 2, 3] and out[1] == (1, False), out

    def inner(i):
        return run_tasks([functools.partial(square, j) for j in range(3)], workers=2)
    for part in run_tasks([functools.partial(inner, i) for i in range(2)], workers=2):
        assert len({pid for _, pid in part}) == 1, "no nested workers"
    assert threading.active_count() == 1, threading.enumerate()
    print("ok")
""")


def test_tasks_in_forked_workers():
    """Results in order from other processes; a DiagramError back with its problems; an error
    that cannot be pickled raised by running the task here; a task whose worker dies run again
    here; no nested workers; no thread left behind."""
    proc = subprocess.run([sys.executable, "-c", FORKED], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0 and proc.stdout.strip() == "ok", proc.stderr


def test_ctrl_c_and_sigterm_during_validate_stop_the_workers_quietly(tmp_path):
    """A signal while validate's workers run: the command's exit code, no traceback of a
    worker, no worker left behind."""
    import signal as sig
    import time
    from pathlib import Path

    root = Path(__file__).resolve().parents[2]
    for signum, code in ((sig.SIGINT, 130), (sig.SIGTERM, 143)):
        env = {**os.environ, "COORDSIM_CACHE_DIR": str(tmp_path / f"cache{signum}")}
        proc = subprocess.Popen([sys.executable, str(root / "cli.py"), "validate",
                                 str(root / "diagrams" / "ch8_two_robots.yaml")],
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
        children: list[int] = []
        deadline = time.monotonic() + 60
        while proc.poll() is None and not children and time.monotonic() < deadline:
            found = subprocess.run(["pgrep", "-P", str(proc.pid)], capture_output=True, text=True).stdout.split()
            children = [int(c) for c in found]
            time.sleep(0.02)
        if not children:  # finished (or one core) before a worker was seen: nothing to test here
            proc.wait()
            pytest.skip("validate ran without workers")
        proc.send_signal(signum)
        out, err = proc.communicate(timeout=60)
        assert proc.returncode == code, err
        assert "Traceback" not in err, err
        time.sleep(0.2)
        for c in children:
            assert not os.path.exists(f"/proc/{c}") or open(f"/proc/{c}/stat").read().split()[2] == "Z"
