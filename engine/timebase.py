"""The base tick: the greatest common divisor of a diagram's sample times."""
from __future__ import annotations

import math
from fractions import Fraction

from .errors import DiagramError, Problem

MAX_TICKS_PER_SAMPLE = 1000  # base ticks per smallest sample time before we call the rates incommensurate
MIN_TIME = 1e-12  # s: the shortest duration, sample time, dt or max_step a diagram may give
MAX_TIME = 1e15   # s: the longest (about 3e7 years); with MIN_TIME, every tick or substep count is finite


def time_range_problem(value: float, what: str) -> str | None:
    """The message for a time ``value`` [s] outside [MIN_TIME, MAX_TIME] (None when inside).
    Every duration, sample time, ``dt`` and ``max_step`` a file gives passes here before use, so
    tick and substep counts (ratios of two of them) are finite and at most MAX_TIME / MIN_TIME."""
    if MIN_TIME <= value <= MAX_TIME:
        return None
    return f"{what} must be between {MIN_TIME:g} s and {MAX_TIME:g} s, got {value!r}"


def _fraction(x: float) -> Fraction:
    """The decimal a user wrote (0.1 -> 1/10, not the nearest binary float)."""
    return Fraction(repr(float(x)))


def common_tick(blocks: dict, sim) -> float:
    """GCD of the blocks' sample times and ``sim.dt`` [s]; DiagramError if none or incommensurate."""
    times = [b.sample_time for b in blocks.values() if b.sample_time is not None]
    if sim.dt is not None:
        times.append(sim.dt)
    if not times:
        raise DiagramError(Problem(sim.loc, "the diagram has no discrete block: give 'simulation.dt' (s), "
                                            "the interval at which outputs are logged"))
    fr = [_fraction(t) for t in times]
    g = fr[0]
    for f in fr[1:]:
        g = Fraction(math.gcd(g.numerator * f.denominator, f.numerator * g.denominator),
                     g.denominator * f.denominator)
    smallest = min(times)
    for t in times:
        msg = time_range_problem(t, "a sample time")
        if msg:
            raise DiagramError(Problem(sim.loc, msg))
    if g == 0 or float(g) < smallest / MAX_TICKS_PER_SAMPLE:
        listed = ", ".join(sorted({f"{t:g} s" for t in times}))
        raise DiagramError(Problem(sim.loc, f"the sample times ({listed}) have no common base tick of at least "
                                            f"1/{MAX_TICKS_PER_SAMPLE} of the smallest one (their greatest common "
                                            f"divisor is {float(g):.3g} s): make them multiples of one base tick"))
    return float(g)


def tick_count(duration: float, h: float) -> int:
    """Number of base ticks of a run: t_k = k h for k = 0 .. floor(duration / h) (the last tick
    at or before ``duration``; a relative 1e-9 absorbs the rounding of decimal durations).
    DiagramError (unlocated) if the ratio is not a finite number; the reader keeps both within
    [MIN_TIME, MAX_TIME], so for a diagram it always is."""
    ratio = duration / h if h > 0 else math.inf
    if not math.isfinite(ratio) or ratio < 0:
        raise DiagramError(Problem(None, f"simulation: duration {duration:g} s over a base tick of {h:g} s "
                                         f"is not a finite number of ticks"))
    return int(math.floor(ratio + 1e-9)) + 1
