"""The base tick: the greatest common divisor of a diagram's sample times."""
from __future__ import annotations

import math
from fractions import Fraction

from .errors import DiagramError, Problem

MAX_TICKS_PER_SAMPLE = 1000  # base ticks per smallest sample time before we call the rates incommensurate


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
    if g == 0 or float(g) < smallest / MAX_TICKS_PER_SAMPLE:
        listed = ", ".join(sorted({f"{t:g} s" for t in times}))
        raise DiagramError(Problem(sim.loc, f"the sample times ({listed}) have no common base tick of at least "
                                            f"1/{MAX_TICKS_PER_SAMPLE} of the smallest one (their greatest common "
                                            f"divisor is {float(g):.3g} s): make them multiples of one base tick"))
    return float(g)


def tick_count(duration: float, h: float) -> int:
    """Number of base ticks of a run: t_k = k h for k = 0 .. floor(duration / h) (the last tick
    at or before ``duration``; a relative 1e-9 absorbs the rounding of decimal durations)."""
    return int(math.floor(duration / h + 1e-9)) + 1
