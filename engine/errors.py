"""Exception hierarchy of coordsim.

Every error a user can cause is a :class:`CoordsimError`; each subclasses a builtin so that
callers may also catch ``ValueError`` / ``RuntimeError`` as usual.
"""
from __future__ import annotations

import difflib
from collections.abc import Iterable
from dataclasses import dataclass


def did_you_mean(word, choices: Iterable, otherwise: str = "", form: str = "'{}'", cutoff: float = 0.6) -> str:
    """The tail of an "unknown name" message: `` (did you mean 'x'?)`` with the closest of
    ``choices`` to ``word`` (written through ``form``, e.g. ``"'simulation.{}'"``), or
    ``otherwise`` (e.g. ``"; allowed: a, b"``) when none is close enough."""
    hint = difflib.get_close_matches(str(word), [str(c) for c in choices], n=1, cutoff=cutoff)
    return f" (did you mean {form.format(hint[0])}?)" if hint else otherwise


@dataclass(frozen=True)
class SourceLocation:
    """A place in a diagram file (1-based line and column)."""

    file: str
    line: int = 0
    col: int = 0

    def __str__(self) -> str:
        if self.line:
            return f"{self.file}:{self.line}:{self.col}"
        return self.file


@dataclass(frozen=True)
class Problem:
    """One validation problem: where it is, which block (if any), and what was expected."""

    location: SourceLocation | None
    message: str
    block: str | None = None

    def __str__(self) -> str:
        where = f"{self.location}: " if self.location else ""
        who = f"block '{self.block}': " if self.block else ""
        return f"{where}{who}{self.message}"


class CoordsimError(Exception):
    """Base of every error coordsim raises on purpose."""


class DiagramError(CoordsimError, ValueError):
    """A diagram is invalid; carries every problem found, not just the first."""

    def __init__(self, problems: list[Problem] | Problem):
        self.problems = [problems] if isinstance(problems, Problem) else list(problems)
        n = len(self.problems)
        in_file = any(p.location is not None and p.location.line for p in self.problems)
        head = f"{n} problem{'s' if n != 1 else ''}" + (" in diagram" if in_file else "")
        super().__init__(head + ":\n" + "\n".join(f"  {p}" for p in self.problems))

    def __reduce__(self):  # picklable (a worker process hands it back): rebuilt from the problems
        return (type(self), (self.problems,))


class ParameterError(CoordsimError, ValueError):
    """A block parameter has a wrong value; raised by blocks, located by the loader."""

    def __init__(self, message: str, param: str | None = None):
        self.param = param
        super().__init__(message)


class SimulationError(CoordsimError, RuntimeError):
    """A run failed after validation (compilation or numerical failure); ``results`` holds the
    samples computed before the failure when there are any."""

    results = None


class DivergenceError(SimulationError):
    """A run produced NaN/Inf or left the configured bound.

    ``time`` is the simulated time in seconds of the first bad value, ``block`` and
    ``signal`` name where it appeared; ``results`` holds everything up to that tick.
    """

    def __init__(self, time: float, block: str, signal: str, value: float, results=None):
        self.time, self.block, self.signal, self.value = time, block, signal, value
        self.results = results
        super().__init__(
            f"simulation diverged at t = {time:.6g} s: block '{block}', signal '{signal}' = {value!r}"
        )


class RunEnded(CoordsimError):
    """A block ended the run before its duration, normally (not a failure): e.g. an FMU that
    requested termination. ``time`` [s] is when it ended, ``block`` who ended it, ``status``
    the run's status (run.json) and ``reason`` the block's words. The interpreted engine keeps
    every sample computed before it was raised (``log``: the samples of the tick whose update
    raised it, when its outputs were complete) and returns the results normally (exit 0)."""

    def __init__(self, time: float, block: str, reason: str, status: str = "terminated"):
        self.time, self.block, self.reason, self.status = float(time), block, reason, status
        self.log = None
        super().__init__(f"block '{block}' ended the run at t = {self.time:.9g} s ({reason})")
