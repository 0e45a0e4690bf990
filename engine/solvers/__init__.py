"""Integration methods for the continuous states over one base tick, one class per method.

A method integrates xdot = f(t, x; S) over [t_k, t_k + h] with everything else in the state
vector ``S`` (discrete states, held outputs) constant -- step 4 of the tick (see
:mod:`~coordsim.engine.compiler`). Each class says what the engine may do with it:

* ``unrolled``: the integration is written out as ``SX`` operations inside the tick (fixed
  steps), so the tick can be compiled to C, take tunable parameters, and split a hold interval
  at a computing delay's switch time; otherwise the method is a CasADi integrator called from
  an ``MX`` tick on the CasADi virtual machine;
* ``prints``: the method's C code may print warnings on stderr (silenced around its calls).

:func:`method` maps ``simulation.solver`` to the method; :data:`NAMES` lists them.
"""
from __future__ import annotations

from typing import Protocol

import casadi as ca


class Method(Protocol):
    """What the tick builder asks of an integration method."""

    name: str
    unrolled: bool
    prints: bool

    def flow(self, rhs, n_x: int, n_state: int, h: float, segments_of, substeps: int, P) -> ca.Function:
        """``flow(t_k, S, P) -> x(t_k + h)``.

        ``rhs(t, x, S)`` -> xdot (``SX``, n_x column) with the continuous part of ``S`` replaced
        by ``x``; ``segments_of(t_k, S)`` -> ``[(t_start, length, S_segment), ...]``, the hold
        intervals of the tick (one, or two around a computing delay's switch; unrolled methods
        only); ``substeps``: fixed steps per segment (unrolled methods only); ``P``: the tick's
        tunable parameters (``SX`` column, unrolled methods only)."""


class RK4:
    """Classical fixed-step Runge-Kutta of order 4, ``substeps`` equal steps per hold interval,
    written into the tick."""

    name = "rk4"
    unrolled = True
    prints = False

    def flow(self, rhs, n_x, n_state, h, segments_of, substeps, P):
        S = ca.SX.sym("S", n_state)
        tk = ca.SX.sym("tk")
        # (S[n:] of an n-vector is 1 x 0, which vertcat would turn into a structural zero)
        rest = S[n_x:] if n_state > n_x else ca.SX(0, 1)
        xs, ts = ca.SX.sym("xs", n_x), ca.SX.sym("ts")
        f = ca.Function("rhs", [ts, xs, S, P], [rhs(ts, xs, ca.vertcat(xs, rest))])
        x = S[:n_x]
        for t_start, length, S_seg in segments_of(tk, S):
            dt = length / substeps
            for i in range(substeps):
                t = t_start + i * dt
                k1 = f(t, x, S_seg, P)
                k2 = f(t + dt / 2, x + dt / 2 * k1, S_seg, P)
                k3 = f(t + dt / 2, x + dt / 2 * k2, S_seg, P)
                k4 = f(t + dt, x + dt * k3, S_seg, P)
                x = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        return ca.Function("flow", [tk, S, P], [x], {"cse": True})


class _Sundials:
    """A SUNDIALS integrator through CasADi (variable step, error control at 1e-10)."""

    plugin = ""
    unrolled = False
    prints = True
    OPTIONS = {"abstol": 1e-10, "reltol": 1e-10, "disable_internal_warnings": True, "show_eval_warnings": False}

    @property
    def name(self) -> str:
        return self.plugin

    def flow(self, rhs, n_x, n_state, h, segments_of, substeps, P):
        S = ca.SX.sym("S", n_state)
        tk = ca.SX.sym("tk")
        rest = S[n_x:] if n_state > n_x else ca.SX(0, 1)
        tau, xs = ca.SX.sym("tau"), ca.SX.sym("xs", n_x)
        ode = rhs(tk + tau, xs, ca.vertcat(xs, rest))
        integ = ca.integrator("flow_int", self.plugin, {"x": xs, "p": ca.vertcat(tk, rest), "t": tau, "ode": ode},
                              0.0, h, dict(self.OPTIONS))
        Sm, tkm = ca.MX.sym("S", n_state), ca.MX.sym("tk")
        rest_m = Sm[n_x:] if n_state > n_x else ca.MX(0, 1)
        xf = integ(x0=Sm[:n_x], p=ca.vertcat(tkm, rest_m))["xf"]
        return ca.Function("flow", [tkm, Sm, ca.MX.sym("P", 0, 1)], [xf])


class CVODES(_Sundials):
    """CVODES (BDF/Adams with error control), for stiff or accuracy-critical plants."""

    plugin = "cvodes"


class IDAS(_Sundials):
    """IDAS (the DAE solver, here on the explicit ODE)."""

    plugin = "idas"


METHODS: dict[str, Method] = {m.name: m for m in (RK4(), CVODES(), IDAS())}
NAMES: tuple[str, ...] = tuple(METHODS)


def method(name: str) -> Method:
    """The integration method called ``name`` (one of :data:`NAMES`)."""
    try:
        return METHODS[name]
    except KeyError:
        raise ValueError(f"unknown solver {name!r} (known: {', '.join(NAMES)})") from None
