"""engine/solvers/: each integration method over one tick of xdot = -a x + b (S holds b)."""
from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from coordsim.engine import solvers


def flow_of(method, a: float, h: float, substeps: int, split=None):
    """flow(t_k, S = [x; b]) of xdot = -a x + b with ``method``; ``split``: (s, b_after) holds b
    for s seconds, then b_after (two segments, as around a computing delay)."""

    def rhs(t, x, S):
        return -a * x + S[1]

    def segments(tk, S):
        if split is None:
            return [(tk, ca.SX(h), S)]
        s, b_after = split
        return [(tk, ca.SX(s), S), (tk + s, ca.SX(h - s), ca.vertcat(S[0], b_after))]

    return method.flow(rhs, 1, 2, h, segments, substeps, ca.SX(0, 1))


def test_rk4_is_the_classical_method_with_fixed_substeps():
    a, h, n, x0, b = 3.0, 0.1, 4, 0.7, 0.5
    f = flow_of(solvers.method("rk4"), a, h, n)
    x = float(f(0.0, [x0, b], np.zeros(0)))
    # RK4 on a linear ODE: x_{i+1} - x* = R(-a dt) (x_i - x*), R(z) = 1 + z + z^2/2 + z^3/6 + z^4/24
    z = -a * h / n
    R = 1 + z + z ** 2 / 2 + z ** 3 / 6 + z ** 4 / 24
    xs = b / a
    assert x == pytest.approx(xs + R ** n * (x0 - xs), rel=1e-14, abs=1e-15)
    assert solvers.method("rk4").unrolled and not solvers.method("rk4").prints


def test_rk4_splits_the_hold_interval_exactly_where_told():
    a, h, s, x0, b0, b1 = 2.0, 0.1, 0.03, 1.0, 0.0, 4.0
    f = flow_of(solvers.method("rk4"), a, h, 200, split=(s, b1))
    x = float(f(0.0, [x0, b0], np.zeros(0)))

    def exact(x, b, t):
        return b / a + (x - b / a) * np.exp(-a * t)

    assert x == pytest.approx(exact(exact(x0, b0, s), b1, h - s), rel=1e-11)


@pytest.mark.parametrize("name", ["cvodes", "idas"])
def test_sundials_methods_meet_their_tolerance(name):
    a, h, x0, b = 3.0, 0.1, 0.7, 0.5
    m = solvers.method(name)
    assert not m.unrolled and m.prints and m.name == name
    f = flow_of(m, a, h, 1)
    x = float(f(0.0, [x0, b], np.zeros(0)))
    assert x == pytest.approx(b / a + (x0 - b / a) * np.exp(-a * h), rel=1e-8)


def test_an_unknown_method_is_refused_with_the_known_ones():
    assert solvers.NAMES == ("rk4", "cvodes", "idas")
    with pytest.raises(ValueError, match="unknown solver 'euler' \\(known: rk4, cvodes, idas\\)"):
        solvers.method("euler")
