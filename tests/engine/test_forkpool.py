"""Tasks shared among forked workers (engine/forkpool.py): the results of a serial run, in
order; errors raised as a serial run raises them; a worker that dies costs nothing but time."""
from __future__ import annotations

import functools
import os
import threading

import pytest

from coordsim.engine import forkpool
from coordsim.engine.errors import DiagramError, Problem, SourceLocation
from coordsim.engine.forkpool import run_tasks

pytestmark = pytest.mark.skipif(not forkpool._can_fork(), reason="no fork start method here")


def square(i):
    return i * i, os.getpid()


def test_results_in_order_and_computed_in_other_processes():
    out = run_tasks([functools.partial(square, i) for i in range(7)], workers=2)
    assert [v for v, _ in out] == [i * i for i in range(7)]
    assert os.getpid() not in {pid for _, pid in out}


def test_one_task_or_one_worker_runs_here():
    assert run_tasks([functools.partial(square, 3)])[0][1] == os.getpid()
    assert {pid for _, pid in run_tasks([functools.partial(square, i) for i in range(3)], workers=1)} == {os.getpid()}


def test_the_worker_count_can_be_capped(monkeypatch):
    monkeypatch.setenv("COORDSIM_WORKERS", "1")
    assert forkpool.available_workers() == 1
    assert {pid for _, pid in run_tasks([functools.partial(square, i) for i in range(3)])} == {os.getpid()}


def bad_diagram(i):
    if i == 2:
        raise DiagramError(Problem(SourceLocation("d.yaml", 4, 3), f"task {i} is wrong", "blk"))
    return i


def test_a_diagram_error_comes_back_with_its_problems():
    with pytest.raises(DiagramError) as info:
        run_tasks([functools.partial(bad_diagram, i) for i in range(4)], workers=2)
    (p,) = info.value.problems
    assert (p.location.file, p.location.line, p.message, p.block) == ("d.yaml", 4, "task 2 is wrong", "blk")


class Unpicklable(Exception):
    def __init__(self, lock):
        super().__init__("unpicklable")
        self.lock = lock

    def __reduce__(self):
        raise TypeError("cannot pickle")


def raise_unpicklable(ran_here: list):
    if not forkpool._IN_WORKER:
        ran_here.append(os.getpid())
    raise Unpicklable(threading.Lock())


def test_an_error_that_cannot_be_pickled_is_raised_by_running_the_task_here():
    ran_here = []
    with pytest.raises(Unpicklable):
        run_tasks([functools.partial(square, 1), functools.partial(raise_unpicklable, ran_here)], workers=2)
    assert ran_here == [os.getpid()]


def die_in_worker(i):
    if forkpool._IN_WORKER and i == 1:
        os._exit(3)  # as a segfault would end the worker
    return i, forkpool._IN_WORKER


def test_a_task_whose_worker_dies_is_run_again_here():
    out = run_tasks([functools.partial(die_in_worker, i) for i in range(4)], workers=2)
    assert [v for v, _ in out] == [0, 1, 2, 3]
    assert out[1] == (1, False)  # done by this process


def test_no_nested_workers():
    def inner(i):
        return run_tasks([functools.partial(square, j) for j in range(3)], workers=2)

    out = run_tasks([functools.partial(inner, i) for i in range(2)], workers=2)
    for part in out:  # each worker ran its inner tasks itself
        assert len({pid for _, pid in part}) == 1
