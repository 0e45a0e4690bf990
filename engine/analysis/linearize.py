"""Linearisation of a diagram's feedback loop from its blocks' CasADi equations.

The loop is broken at a *break element*: by default the diagram's ``computing_delay`` block
(its input ``u`` is the controller's output, its output ``y`` what the plant receives), or a
named output port ``block.port`` of a discrete block. The analysis replaces the element by an
ideal delay xi of a zero-order-held signal: w(t) = u_c(j Ts) for t in [j Ts, (j+1) Ts)
(Ts the element's sample time) and v(t) = w(t - xi) is what the element's consumers see.

Every block of the loop (the blocks on a path from the element's output back to its input;
sources upstream and metrics downstream are held at their operating values) is linearised
at the operating point with CasADi's exact Jacobians of its declared equations:

* continuous block: dx/dt = A dx + B du, dy = C dx + D du;
* discrete block (sample time N h): z+ = A z + B u, y = C z + D u at its hits, held between.

Each block's equations must be differentiable there: the Jacobian is compared with one-sided
Jacobians and a central difference along every state and input coordinate; a kink or a jump
(a dead zone or a saturation exactly at its corner, abs(u) at 0, ...) is a located
:class:`~coordsim.engine.errors.DiagramError`.

From these, :class:`LinearLoop` builds the exact sampled-data model of the loop over the base
tick h (the engine's tick semantics: outputs at t_k, discrete updates at their hits, continuous
states integrated over [t_k, t_k + h] with every discrete output held -- here exactly, by
matrix exponentials, with the delayed signal switching at t_k + sigma inside the tick), for any
delay xi = q h + sigma, 0 <= sigma < h (the modified z-transform of the continuous part:
Eq. 8.6/8.7 generalised). A multirate loop is periodic with the period P h, P the least
common multiple of the blocks' ticks per sample; its stability is that of the monodromy
matrix (the product of the P tick maps). It also gives the open loop as python-control
systems: discrete (lifted over the period, dt = P h; with one break sample per period this is
the ordinary G(z) from v(j) to u_c(j)) and continuous (discrete blocks replaced by their Tustin
equivalents).

Units: seconds; the operating point is the state of the engine's layout at time ``t``.
"""
from __future__ import annotations

import math
import re
import weakref
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import casadi as ca
import numpy as np

from ..block import Context
from ..errors import DiagramError, Problem, SourceLocation
from .matrix_exp import zoh_integral as _zoh_integral

if TYPE_CHECKING:  # python-control is imported only where an open loop is built (start-up cost)
    import control

__all__ = [
    "BlockLinearization",
    "OperatingPoint",
    "LinearLoop",
    "linearize_block",
    "operating_point",
    "linearize_loop",
    "tustin_d2c",
]

DIFF_TOL = 1e-4        # relative mismatch of one-sided Jacobians that counts as a kink


# --------------------------------------------------------------------------- one block


@dataclass(frozen=True)
class BlockLinearization:
    """Jacobians of one block at its operating point.

    ``kind`` "continuous": dx/dt = A dx + B du, dy = C dx + D du; "discrete" (sample time
    ``Ts``): z(k+1) = A z + B u, y = C z + D u at its hits. ``u`` stacks the input ports and
    ``y`` the output ports in the block's declared order (``inputs``/``outputs``: (port, size)).
    ``x0``/``u0``/``y0``: the operating values.
    """

    name: str
    type: str
    kind: str
    Ts: float | None
    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    inputs: tuple
    outputs: tuple
    x0: np.ndarray
    u0: np.ndarray
    y0: np.ndarray
    n0: np.ndarray = None     # derivatives (continuous) or next state (discrete) at the point
    support: tuple = None     # (|C|, |D|, |A|, |B|) largest at the point and on both sides of it
    problem: Problem = None   # not differentiable at the point (check="defer")

    def residual(self) -> float:
        """How far the point is from an equilibrium of the block: max |dx/dt| (continuous) or
        max |z(k+1) - z(k)| (discrete) at the operating values (0 without state)."""
        if self.n0 is None or not self.n0.size:
            return 0.0
        return float(np.max(np.abs(self.n0 - (self.x0 if self.kind == "discrete" else 0.0))))

    def in_slice(self, port: str) -> slice:
        return _port_slice(self.inputs, port)

    def out_slice(self, port: str) -> slice:
        return _port_slice(self.outputs, port)


def _port_slice(ports, name) -> slice:
    off = 0
    for p, n in ports:
        if p == name:
            return slice(off, off + n)
        off += n
    raise KeyError(name)


def _ident(name: str) -> str:
    return "b_" + re.sub(r"_+", "_", re.sub(r"\W", "_", name)).strip("_")


def _arguments(block, t, X, U: list, h: float, zeros) -> list:
    """The argument list [t, k, x, z, w, *u] of the block's shared functions
    (:func:`~coordsim.engine.symbolic.functions`) with ``X`` its state (continuous x or discrete
    z, the other empty), k = t / h and noise 0; ``zeros(n)`` makes the absent parts."""
    discrete = block.sample_time is not None
    x = zeros(block.n_cstate) if discrete else X
    z = X if discrete else zeros(block.n_dstate)
    return [t, t / h, x, z, zeros(block.n_noise), *U]


def _block_function(block, h: float, t: float | None = None):
    """(F(t, X, U) -> [Y, N, dY/dX, dY/dU, dN/dX, dN/dU], nX, nU): Y the stacked outputs, N
    the derivatives (continuous) or the update (discrete), X the state; noise at 0. Made from
    the block's shared functions (its equations are not written again) and kept on the block
    per tick ``h`` (a block is reused by the builds of one process).

    With a time ``t`` [s] the equations are first evaluated at that time (t and k numbers):
    branches on the time fold away, e.g. a coordinator before its start time, whose search
    then drops out of Y and N. When that makes the equations less than half as large the
    Jacobians are taken of those (F then ignores its t argument and holds at ``t`` only),
    else of the equations for every t."""
    from .. import symbolic

    owner, cache = block.__dict__.get("_linearize_functions", (None, None))
    if owner is None or owner() is not block:  # none yet, or a copy's (copy.copy shares __dict__ entries)
        cache = {}
        block.__dict__["_linearize_functions"] = (weakref.ref(block), cache)
    if (h, t) in cache:
        return cache[(h, t)]
    fns = symbolic.functions(block)
    discrete = block.sample_time is not None
    nX = block.n_dstate if discrete else block.n_cstate
    X = ca.SX.sym("X", nX)
    u = [ca.SX.sym(p.name, p.size) for p in block.input_ports()]
    U = ca.vertcat(*u) if u else ca.SX(0, 1)

    def equations(tt):
        args = _arguments(block, tt, X, u, h, lambda n: ca.SX.zeros(n, 1))
        ys = fns.outputs.call(args)
        Y = ca.vertcat(*[ca.vec(ca.SX(y)) for y in ys]) if ys else ca.SX(0, 1)
        if nX:
            N = ca.vec(ca.SX((fns.update if discrete else fns.derivatives).call(args)[0]))
        else:
            N = ca.SX(0, 1)
        return Y, N

    def function(tt, Y, N):
        return (ca.Function(_ident(block.name) + "_lin", [tt, X, U],
                            [Y, N, ca.jacobian(Y, X), ca.jacobian(Y, U), ca.jacobian(N, X), ca.jacobian(N, U)]),
                nX, U.numel())

    t_sym = ca.SX.sym("t")
    if (h, None) in cache:
        generic, n_generic = None, cache[("nodes", h)]
    else:
        generic = equations(t_sym)
        n_generic = cache[("nodes", h)] = ca.n_nodes(ca.vertcat(*generic))
    if t is not None:
        Yt, Nt = equations(ca.DM(float(t)))
        if 2 * ca.n_nodes(ca.vertcat(Yt, Nt)) < n_generic:
            cache[(h, t)] = function(t_sym, Yt, Nt)
            return cache[(h, t)]
    if (h, None) not in cache:
        cache[(h, None)] = function(t_sym, *generic)
    if t is not None:
        cache[(h, t)] = cache[(h, None)]
    return cache[(h, None)]


def _coord_names(block, nX) -> list[str]:
    names = block.state_names()
    discrete = block.sample_time is not None
    if discrete:
        names = names[block.n_cstate:]
    names = [names[i] if i < len(names) else f"{'z' if discrete else 'x'}[{i}]" for i in range(nX)]
    for p in block.input_ports():
        names += [f"input {p.name}[{i}]" if p.size > 1 else f"input {p.name}" for i in range(p.size)]
    return names


def _row_name(block, nX, j) -> str:
    """Name of row j of [outputs; derivatives or update] of a block."""
    for p in block.output_ports():
        if j < p.size:
            return f"output {p.name}" + (f"[{j}]" if p.size > 1 else "")
        j -= p.size
    discrete = block.sample_time is not None
    names = _coord_names(block, nX)
    return (f"next {names[j]}" if discrete else f"d{names[j]}/dt") if j < nX else f"row {j}"


def linearize_block(block, t: float, state, inputs: dict, h: float, loc: SourceLocation | None = None,
                    check: bool = True) -> BlockLinearization:
    """Linearise one symbolic block at time ``t`` [s], state ``state`` (continuous x or
    discrete z) and input values ``inputs`` {port: array}; ``h`` the base tick (for ctx.k).

    With ``check`` the equations must be differentiable at the point (see the module
    docstring); otherwise, and for a block without CasADi equations, a DiagramError located at
    ``loc`` is raised.
    """
    if not block.SYMBOLIC:
        raise DiagramError(Problem(loc, f"block type '{block.TYPE}' has no CasADi equations (plain Python): the "
                                        f"loop through it cannot be linearised; keep it out of the analysed loop",
                                   block.name))
    F, nX, nU = _block_function(block, h, t)
    X0 = np.asarray(state, dtype=float).reshape(-1)
    U0 = np.concatenate([np.asarray(inputs[p.name], dtype=float).reshape(-1) for p in block.input_ports()]) \
        if block.input_ports() else np.zeros(0)

    # the outputs' sparsity is structural (the same at every point): values are read as
    # nonzeros and scattered, which is much cheaper than DM -> dense for a large sparse Jacobian
    sps = [F.sparsity_out(i) for i in range(F.n_out())]
    trip = [tuple(np.asarray(v, dtype=int) for v in sp.get_triplet()) for sp in sps]

    # evaluated through CasADi's buffer interface: the nonzeros are written straight into numpy
    # arrays (no DM objects, no lists; the check below evaluates F 2 (nX + nU) times)
    buf, run = F.buffer()
    args = [np.full(1, float(t)), np.zeros(nX), np.zeros(nU)]
    res = [np.zeros(sp.nnz()) for sp in sps]
    for i, a in enumerate(args):
        if a.size:
            buf.set_arg(i, memoryview(a))
    for i, r in enumerate(res):
        if r.size:
            buf.set_res(i, memoryview(r))

    def ev_nz(X, U):
        args[1][:] = X
        args[2][:] = U
        run()
        return [r.copy() for r in res]

    def dense(i, nz):
        out = np.zeros(sps[i].shape)
        out[trip[i]] = nz
        return out

    def ev(X, U):
        return [dense(i, nz) for i, nz in enumerate(ev_nz(X, U))]

    Y0, N0, CY, DY, AN, BN = ev(X0, U0)
    if not (np.all(np.isfinite(Y0)) and np.all(np.isfinite(N0))):
        raise DiagramError(Problem(loc, f"the equations are not finite at the operating point (t = {t:g} s)",
                                   block.name))
    for M in (CY, DY, AN, BN):
        if not np.all(np.isfinite(M)):
            raise DiagramError(Problem(loc, f"the Jacobian of the equations is not finite at the operating point "
                                            f"(t = {t:g} s): the loop cannot be linearised there", block.name))
    n_y = Y0.size
    problem, support = None, None
    if check and nX + nU:
        offs = ((0, 0), (0, nX), (n_y, 0), (n_y, nX))  # CY, DY, AN, BN in [[CY, DY], [AN, BN]]
        jac = (np.concatenate([trip[2 + j][0] + offs[j][0] for j in range(4)]),
               np.concatenate([trip[2 + j][1] + offs[j][1] for j in range(4)]))

        def ev_sparse(X, U):
            nz = ev_nz(X, U)
            return np.concatenate([dense(0, nz[0]).reshape(-1), dense(1, nz[1]).reshape(-1)]), np.concatenate(nz[2:])

        problem, Jany = _check_differentiable(block, t, X0, U0, nX, ev_sparse, jac, (Y0, N0, CY, DY, AN, BN), loc)
        if problem is not None and check != "defer":
            raise DiagramError(problem)
        support = (Jany[:n_y, :nX], Jany[:n_y, nX:], Jany[n_y:, :nX], Jany[n_y:, nX:])
    ins = tuple((p.name, p.size) for p in block.input_ports())
    outs = tuple((p.name, p.size) for p in block.output_ports())
    kind = "discrete" if block.sample_time is not None else "continuous"
    return BlockLinearization(block.name, block.TYPE, kind, block.sample_time,
                              AN.reshape(nX, nX), BN.reshape(nX, nU), CY.reshape(n_y, nX), DY.reshape(n_y, nU),
                              ins, outs, X0, U0, Y0.reshape(-1), N0.reshape(-1), support, problem)


def _check_differentiable(block, t, X0, U0, nX, ev, jac, at0, loc):
    """(problem, Jany): ``problem`` None when the one-sided Jacobians and a central difference
    along every coordinate agree with the Jacobian at the point, else the first kink or jump
    found; ``Jany`` the elementwise largest |Jacobian| at the point and on both sides.

    ``ev(X, U)`` gives ([Y; N] (dense), the Jacobian's structural nonzeros) and ``jac`` their
    (row, column) in [[dY/dX, dY/dU], [dN/dX, dN/dU]]: off its sparsity the Jacobian is 0 at
    every point, so both sides are compared on the nonzeros only."""
    p0 = np.concatenate([X0, U0])
    Y0, N0, CY, DY, AN, BN = at0
    J0 = np.vstack([np.hstack([CY, DY]), np.hstack([AN, BN])]) if (Y0.size + N0.size) else np.zeros((0, p0.size))
    rows, cols = jac
    scale = 1.0 + np.max(np.abs(J0), initial=0.0)
    names = _coord_names(block, nX)
    Jany_nz = np.abs(J0[rows, cols])
    problem = None
    for i in range(p0.size):
        d = 1e-7 * (1.0 + abs(p0[i]))
        sides = []
        for s in (1.0, -1.0):
            p = p0.copy()
            p[i] += s * d
            sides.append(ev(p[:nX], p[nX:]))
        (fp, Jp), (fm, Jm) = sides
        Jany_nz = np.maximum(Jany_nz, np.maximum(np.abs(Jp), np.abs(Jm)))
        if problem is not None:
            continue
        fd = (fp - fm) / (2 * d)
        col = J0[:, i]
        gap = np.abs(Jp - Jm)
        jump = np.max(gap, initial=0.0) > DIFF_TOL * scale
        slope = np.max(np.abs(fd - col), initial=0.0) > DIFF_TOL * (1.0 + np.max(np.abs(col), initial=0.0))
        if jump or slope:
            if jump:
                e = int(np.argmax(gap))
                j, c = int(rows[e]), int(cols[e])
                what = "the slopes on the two sides differ"
                sl = f" (d[{_row_name(block, nX, j)}]/d[{names[c]}]: {Jm[e]:.4g} below, {Jp[e]:.4g} above)"
            else:
                j = int(np.argmax(np.abs(fd - col)))
                what = ("the function jumps or bends there (central difference "
                        f"{fd[j]:.4g} against the Jacobian {col[j]:.4g} for {_row_name(block, nX, j)})")
                sl = ""
            problem = Problem(loc, f"the equations of this block are not differentiable at the operating "
                                   f"point (t = {t:g} s): at {names[i]} = {p0[i]:.6g} {what}{sl}, so the "
                                   f"Jacobian is not defined and the loop cannot be linearised there; "
                                   f"choose another operating point or take the nonlinearity out of the loop",
                              block.name)
    Jany = np.abs(J0)
    Jany[rows, cols] = Jany_nz
    return problem, Jany


# --------------------------------------------------------------------------- operating point


@dataclass
class OperatingPoint:
    """A point of a diagram's trajectory: time ``t`` [s] (tick ``k``), the engine state ``S``
    (layout of :func:`~coordsim.engine.compiler.make_layout`), every signal's value
    ``values[(block, port)]`` at t and a description."""

    t: float
    k: int
    S: np.ndarray
    values: dict
    description: str
    residual: float | None = None      # steady state: |change over one period| (None otherwise)


def _block_state(block, lay, S):
    name = block.name
    if block.sample_time is not None:
        return S[lay.z[name]] if name in lay.z else np.zeros(0)
    return S[lay.x[name]] if name in lay.x else np.zeros(0)


def _signal_values(system, lay, S, k: int) -> dict:
    """Every output port's value at tick k from the engine state S (noise 0), the engine's
    step 1: continuous outputs evaluated, discrete ones at a hit evaluated, else held."""
    h = lay.h
    t = k * h
    from .. import symbolic

    vals: dict = {}
    cache: dict = {}
    fns: dict = {}
    for name, port in system.order:
        b = system.blocks[name]
        if b.sample_time is not None and k % lay.ticks[name] != 0:
            vals[(name, port)] = np.asarray(S[lay.held[(name, port)]], dtype=float)
            continue
        if name not in cache or port not in cache[name]:
            u = {}
            for p in b.input_ports():
                src = system.source.get((name, p.name))
                u[p.name] = vals.get(src, np.zeros(p.size)) if src is not None else np.zeros(p.size)
            if b.SYMBOLIC:  # the block's shared outputs function (no Jacobian needed here)
                if name not in fns:
                    fns[name] = symbolic.functions(b).outputs
                X = _block_state(b, lay, S)
                args = _arguments(b, float(t), X, [np.asarray(u[p.name], dtype=float).reshape(-1)
                                                    for p in b.input_ports()], h, np.zeros)
                ys = fns[name](*args)
                ys = [ys] if len(b.output_ports()) == 1 else ys
                out = {p.name: np.array(y, dtype=float).reshape(-1) for p, y in zip(b.output_ports(), ys)}
            else:
                ctx = Context(float(t), float(k), _block_state(b, lay, S) if b.sample_time is None else np.zeros(0),
                              _block_state(b, lay, S) if b.sample_time is not None else np.zeros(0),
                              {kk: np.asarray(v, float).reshape(-1) for kk, v in u.items()},
                              np.zeros(b.n_noise), b.sample_time)
                out = {kk: np.asarray(v, float).reshape(-1) for kk, v in b.outputs(ctx).items()}
            complete = all(system.source.get((name, p.name)) in vals for p in b.input_ports())
            if complete:
                cache[name] = out
            vals[(name, port)] = out[port]
            continue
        vals[(name, port)] = cache[name][port]
    return vals


def operating_point(path: str | Path, overrides: dict | None = None, at="initial", states: dict | None = None,
                    loc: SourceLocation | None = None) -> tuple:
    """(system, layout, OperatingPoint) of the diagram at ``path`` with ``overrides``.

    ``at``: ``"initial"`` (the diagram's initial state at t = 0), a time t >= 0 [s] (the state
    of a simulation run up to t, rounded down to a base tick), or ``"steady_state"`` (the state
    at the end of a run of the diagram's duration; ``residual`` says how steady it is).
    ``states`` {block: values} replaces those blocks' states (continuous x or discrete z) at
    that point. Runs on the CasADi VM (no C compilation).
    """
    from ..build import build_system
    from ..compiler import initial_state, make_layout
    from ..simulate import compile_system
    from ..diagram.reader import load_diagram

    ov = dict(overrides or {})
    system = build_system(load_diagram(path, ov))
    lay = make_layout(system)
    h = lay.h
    if at == "initial" or (isinstance(at, (int, float)) and not isinstance(at, bool) and at < h / 2):
        k, S, desc, resid = 0, initial_state(system, lay), "the diagram's initial state at t = 0", None
    else:
        if at == "steady_state":
            T = system.diagram.sim.duration
        else:
            T = float(at)
        k = max(2, int(math.floor(T / h + 1e-9)))     # a run of (k - 1) h >= h ends in the state at t_k
        d = load_diagram(path, {**ov, "simulation.duration": (k - 1) * h, "simulation.jit": "off"})
        from dataclasses import replace
        d = replace(d, metrics=())
        sysr = build_system(d)
        res = compile_system(sysr, "off").run()
        S = np.asarray(res.final_state, dtype=float)
        resid = None
        desc = f"the state of a run at t = {k * h:g} s (frozen there)"
        if at == "steady_state":
            desc = f"the state at the end of a run of {k * h:g} s (steady state)"
    if states:
        for bname, vals in states.items():
            b = system.blocks.get(bname)
            if b is None:
                raise DiagramError(Problem(loc, f"operating point: no block '{bname}'"))
            sl = lay.z.get(bname) if b.sample_time is not None else lay.x.get(bname)
            v = np.atleast_1d(np.asarray(vals, dtype=float)).reshape(-1)
            if sl is None or v.size != sl.stop - sl.start:
                n = 0 if sl is None else sl.stop - sl.start
                raise DiagramError(Problem(loc, f"operating point: block '{bname}' has {n} state values, got {v.size}"))
            S[sl] = v
        desc += "; states set: " + ", ".join(f"{b} = {np.round(np.atleast_1d(v), 6).tolist()}" for b, v in states.items())
    values = _signal_values(system, lay, S, k)
    op = OperatingPoint(k * h, k, S, values, desc, resid)
    return system, lay, op


# --------------------------------------------------------------------------- fixed modes


def fixed_modes(A, B, C, tol: float = 1e-9) -> np.ndarray:
    """Eigenvalues of the modes of (A, B, C) that are uncontrollable from B or unobservable at C
    (a Kalman decomposition by SVDs of the controllability and observability matrices): the
    modes no feedback from the output to the input moves."""
    A, B, C = (np.atleast_2d(np.asarray(M, dtype=float)) for M in (A, B, C))
    n = A.shape[0]
    fixed: list = []
    if n == 0:
        return np.zeros(0, dtype=complex)

    def split(M):
        U, sv, _ = np.linalg.svd(M, full_matrices=True)
        r = int(np.sum(sv > tol * max(1.0, sv[0] if sv.size else 0.0)))
        return U[:, :r], U[:, r:]

    K = [B]
    for _ in range(n - 1):
        K.append(A @ K[-1])
    Vc, Vu = split(np.hstack(K))
    if Vu.shape[1]:
        fixed += list(np.linalg.eigvals(Vu.T @ A @ Vu))
    Ac, Cc = Vc.T @ A @ Vc, C @ Vc
    m = Ac.shape[0]
    if m:
        O = [Cc]
        for _ in range(m - 1):
            O.append(O[-1] @ Ac)
        _, Wn = split(np.vstack(O).T)
        if Wn.shape[1]:
            fixed += list(np.linalg.eigvals(Wn.T @ Ac @ Wn))
    return np.array(fixed, dtype=complex)


def remove_modes(ev, fixed, rtol: float = 1e-6) -> np.ndarray:
    """``ev`` without one close match (relative ``rtol``) of each value of ``fixed``."""
    ev = list(np.asarray(ev, dtype=complex))
    for f in np.asarray(fixed, dtype=complex):
        if not ev:
            break
        j = int(np.argmin([abs(e - f) for e in ev]))
        if abs(ev[j] - f) <= rtol * max(1.0, abs(f)):
            ev.pop(j)
    return np.array(ev, dtype=complex)


# --------------------------------------------------------------------------- Tustin


def tustin_d2c(A, B, C, D, Ts: float):
    """Continuous (A, B, C, D) whose Tustin (bilinear) discretisation at ``Ts`` is the given
    discrete model; None when the discrete A has an eigenvalue at -1 (no equivalent)."""
    A, B, C, D = (np.atleast_2d(np.asarray(M, dtype=float)) for M in (A, B, C, D))
    n = A.shape[0]
    if n == 0:
        return A, B, C, D
    I = np.eye(n)
    M = A + I
    if np.linalg.cond(M) > 1e12:
        return None
    Ac = (2.0 / Ts) * (A - I) @ np.linalg.inv(M)
    ima = I - (Ts / 2.0) * Ac
    Bc = ima @ B / Ts
    Cc = C @ ima
    Dc = D - 0.5 * Cc @ B
    return Ac, Bc, Cc, Dc


# --------------------------------------------------------------------------- the loop


@dataclass
class LinearLoop:
    """The linearised loop of a diagram broken at one element (see the module docstring).

    ``break_at``: (block, port) whose consumers see the delayed signal v; ``source``: the
    signal u_c that the element samples (its input); ``Ts`` the element's sample time, ``h``
    the base tick, ``P`` the period in ticks, ``NE`` the element's ticks per sample; ``blocks``
    the loop's block linearisations (in the diagram's order); ``nv`` the size of v.
    """

    diagram: str
    system: object
    op: OperatingPoint
    break_at: tuple
    source: tuple
    element: str
    Ts: float
    h: float
    P: int
    NE: int
    blocks: dict
    nv: int
    overrides: dict = field(default_factory=dict)
    notes: list = field(default_factory=list)

    # ---- description
    def continuous_blocks(self) -> list[str]:
        return [n for n, b in self.blocks.items() if b.kind == "continuous"]

    def discrete_blocks(self) -> list[str]:
        return [n for n, b in self.blocks.items() if b.kind == "discrete"]

    def describe(self) -> str:
        """One line naming the analysed model: break point, plant and controller blocks,
        operating point."""
        def lst(names):
            out = []
            for n in names:
                b = self.blocks[n]
                out.append(f"{n} ({b.type}" + (f", Ts {b.Ts * 1e3:g} ms" if b.Ts else "") + ")")
            return ", ".join(out) or "none"
        brk = f"{self.break_at[0]}.{self.break_at[1]}"
        src = f"{self.source[0]}.{self.source[1]}"
        ov = (" with " + ", ".join(f"{k} = {v}" for k, v in self.overrides.items())) if self.overrides else ""
        v0 = self.op.values.get(self.source)
        at = "" if v0 is None else f", {np.array2string(np.asarray(v0), precision=4, separator=', ')} at the operating point"
        return (f"loop broken at {brk} (delayed copy of {src}{at}, sampled every {self.Ts * 1e3:g} ms); "
                f"continuous part: {lst(self.continuous_blocks())}; discrete part: {lst(self.discrete_blocks())}; "
                f"operating point: {self.op.description}{ov}")

    # ---- the state of the sampled-data model
    def _index(self):
        if hasattr(self, "_idx"):
            return self._idx
        xs, zs, hs = {}, {}, {}
        n = 0
        for name, b in self.blocks.items():
            if b.kind == "continuous" and b.A.shape[0]:
                xs[name] = slice(n, n + b.A.shape[0]); n += b.A.shape[0]
        nx = n
        for name, b in self.blocks.items():
            if b.kind == "discrete" and b.A.shape[0]:
                zs[name] = slice(n, n + b.A.shape[0]); n += b.A.shape[0]
        nxz = n
        for name, b in self.blocks.items():
            if b.kind == "discrete":
                for p, size in b.outputs:
                    hs[(name, p)] = slice(n, n + size); n += size
        self._idx = (xs, zs, hs, nx, nxz, n)
        return self._idx

    @property
    def n_state(self) -> int:
        return self._index()[5]

    def _eval(self, hits: set):
        """Every loop signal at one instant as a matrix over [s; v] (s the model state)."""
        xs, zs, hs, nx, nxz, ns = self._index()
        ncol = ns + self.nv
        sysm = self.system
        vals = {}

        def selector(sl):
            M = np.zeros((sl.stop - sl.start, ncol))
            M[:, sl] = np.eye(sl.stop - sl.start)
            return M

        vsel = np.zeros((self.nv, ncol))
        vsel[:, ns:] = np.eye(self.nv)

        def input_of(name, port, size):
            src = sysm.source.get((name, port))
            if src == self.break_at:
                return vsel
            if src is not None and src[0] in self.blocks:
                return vals.get(src)
            return np.zeros((size, ncol))

        for name, port in sysm.order:
            if name not in self.blocks:
                continue
            b = self.blocks[name]
            osl = b.out_slice(port)
            if b.kind == "discrete" and name not in hits:
                vals[(name, port)] = selector(hs[(name, port)])
                continue
            X = selector(xs[name] if b.kind == "continuous" else zs[name]) if b.A.shape[0] else np.zeros((0, ncol))
            M = b.C[osl] @ X if X.shape[0] else np.zeros((osl.stop - osl.start, ncol))
            ft = sysm.feedthrough.get(name, set())
            for ip, size in b.inputs:
                if (ip, port) not in ft:
                    continue
                isl = b.in_slice(ip)
                Dp = b.D[osl, isl]
                if not np.any(Dp):
                    continue
                U = input_of(name, ip, size)
                M = M + Dp @ U
            vals[(name, port)] = M
        return vals

    def _inputs(self, name, vals):
        b = self.blocks[name]
        xs, zs, hs, nx, nxz, ns = self._index()
        ncol = ns + self.nv
        parts = []
        for ip, size in b.inputs:
            src = self.system.source.get((name, ip))
            if src == self.break_at:
                M = np.zeros((size, ncol)); M[:, ns:] = np.eye(size)
            elif src is not None and src[0] in self.blocks:
                M = vals[src]
            else:
                M = np.zeros((size, ncol))
            parts.append(M)
        return np.vstack(parts) if parts else np.zeros((0, ncol))

    def _hits(self, k: int) -> set:
        return {n for n, b in self.blocks.items() if b.kind == "discrete" and k % round(b.Ts / self.h) == 0}

    def _phase(self, k: int):
        """(Nd, Uc, hitE) at tick k: Nd maps [s; v_k] to the next [z; held] (discrete part),
        Uc to the element's input u_c(t_k)."""
        if not hasattr(self, "_phases"):
            self._phases = {}
        key = k % self.P
        if key in self._phases:
            return self._phases[key]
        xs, zs, hs, nx, nxz, ns = self._index()
        ncol = ns + self.nv
        hits = self._hits(key)
        vals = self._eval(hits)
        Nd = np.zeros((ns - nx, ncol))
        for name, b in self.blocks.items():
            if b.kind != "discrete":
                continue
            if name in hits:
                if name in zs:
                    U = self._inputs(name, vals)
                    Z = np.zeros((b.A.shape[0], ncol)); Z[:, zs[name]] = np.eye(b.A.shape[0])
                    Nd[zs[name].start - nx:zs[name].stop - nx] = b.A @ Z + b.B @ U
                for p, _ in b.outputs:
                    sl = hs[(name, p)]
                    Nd[sl.start - nx:sl.stop - nx] = vals[(name, p)]
            else:
                if name in zs:
                    Nd[zs[name].start - nx:zs[name].stop - nx, zs[name]] = np.eye(b.A.shape[0])
                for p, _ in b.outputs:
                    sl = hs[(name, p)]
                    Nd[sl.start - nx:sl.stop - nx, sl] = np.eye(sl.stop - sl.start)
        Uc = self._source_expr(vals)
        hitE = key % self.NE == 0
        self._phases[key] = (Nd, Uc, hitE)
        return self._phases[key]

    def _source_expr(self, vals):
        src = self.source
        if src in vals:
            return vals[src]
        xs, zs, hs, nx, nxz, ns = self._index()
        return np.zeros((self.nv, ns + self.nv))   # u_c does not depend on the loop (no loop)

    def _flow(self):
        """(Ac, Bh, Bv): dx/dt = Ac x + Bh held + Bv v between ticks (discrete outputs held)."""
        if hasattr(self, "_flow_m"):
            return self._flow_m
        xs, zs, hs, nx, nxz, ns = self._index()
        ncol = ns + self.nv
        vals = self._eval(set())
        F = np.zeros((nx, ncol))
        for name, sl in xs.items():
            b = self.blocks[name]
            X = np.zeros((sl.stop - sl.start, ncol)); X[:, sl] = np.eye(sl.stop - sl.start)
            F[sl] = b.A @ X + b.B @ self._inputs(name, vals)
        self._flow_m = (F[:, :nx], F[:, nxz:ns], F[:, ns:])
        return self._flow_m

    def _zoh(self, sigma: float):
        """Exact integrals over one tick: (Phi, Gh, Gbefore, Gafter) with x+ = Phi x + Gh held+
        + Gbefore v_before + Gafter v_after, v switching at sigma (cached per sigma)."""
        cache = self.__dict__.setdefault("_zoh_cache", {})
        if sigma not in cache:
            if len(cache) > 64:
                cache.clear()
            cache[sigma] = self._zoh_compute(sigma)
        return cache[sigma]

    def _zoh_compute(self, sigma: float):
        Ac, Bh, Bv = self._flow()
        h = self.h
        nx = Ac.shape[0]
        if nx == 0:
            z = np.zeros((0, 0))
            return z, np.zeros((0, Bh.shape[1])), np.zeros((0, self.nv)), np.zeros((0, self.nv))
        Bin = np.hstack([Bh, Bv])
        Phi, G = _zoh_integral(Ac, Bin, h)
        Gh = G[:, :Bh.shape[1]]
        if sigma <= 0:
            return Phi, Gh, np.zeros((nx, self.nv)), G[:, Bh.shape[1]:]
        E1, G1 = _zoh_integral(Ac, Bv, h - sigma)      # after the switch
        _, G0 = _zoh_integral(Ac, Bv, sigma)
        return Phi, Gh, E1 @ G0, G1

    def tick_matrices(self, xi: float) -> list[np.ndarray]:
        """The P tick maps a(k+1) = F_k a(k) of the loop closed through the delay xi >= 0 [s].

        a = [s; c_0; ...; c_{L-1}]: the model state and the element's last L = m + 2 samples
        w (m = floor(xi / Ts)), newest first; they shift at the element's hits. On the tick
        [t_k, t_k + h) the consumers see w_{floor((t - xi)/Ts)}: one value, or two with the
        switch at the offset where (t - xi)/Ts crosses an integer (exact ZOH on both parts)."""
        xs, zs, hs, nx, nxz, ns = self._index()
        nv = self.nv
        xi = float(xi)
        Ts, h = self.Ts, self.h
        m = int(math.floor(xi / Ts + 1e-12))
        L = m + 2
        N = ns + L * nv
        I_N = np.eye(N)
        slot = lambda i: slice(ns + i * nv, ns + (i + 1) * nv)
        S = np.zeros((ns, N)); S[:, :ns] = np.eye(ns)
        out = []
        for k in range(self.P):
            Nd, Uc, hitE = self._phase(k)
            r = (k % self.NE) * h
            d0 = int(math.floor((r - xi) / Ts + 1e-9))
            t_sw = (d0 + 1) * Ts + xi - r
            sigma = t_sw if t_sw < h * (1 - 1e-12) and t_sw > h * 1e-12 else 0.0

            def w(d, new):
                """w_{j+d} (j this tick's sample) as rows over a (``new``: w_j at a hit)."""
                if hitE:
                    return new if d == 0 else I_N[slot(-d - 1)]
                return I_N[slot(-d)]

            if hitE and d0 >= 0:                      # no delay: v(t_k) is this tick's sample
                Us, Uv = Uc[:, :ns], Uc[:, ns:]
                try:
                    Wnew = np.linalg.solve(np.eye(nv) - Uv, Us @ S)
                except np.linalg.LinAlgError:
                    raise DiagramError(Problem(None, f"the loop through {self.element} is an algebraic loop "
                                                     f"without delay (singular I - D)")) from None
                Vk = Wnew
            else:
                Vk = w(d0, None)
                Wnew = Uc @ np.vstack([S, Vk]) if hitE else None
            Vafter = w(d0 + 1, Wnew) if sigma > 0 else Vk
            Phi, Gh, Gb, Ga = self._zoh(sigma)
            F = np.zeros((N, N))
            disc = Nd @ np.vstack([S, Vk])            # next [z; held]
            F[nx:ns] = disc
            if nx:
                F[:nx] = Phi @ S[:nx] + Gh @ disc[nxz - nx:] + Gb @ Vk + Ga @ Vafter
            if hitE:
                F[slot(0)] = Wnew
                for i in range(1, L):
                    F[slot(i)] = I_N[slot(i - 1)]
            else:
                for i in range(L):
                    F[slot(i)] = I_N[slot(i)]
            out.append(F)
        return out

    def fixed_modes(self) -> np.ndarray:
        """Eigenvalues (per period) of the modes the loop does not touch: uncontrollable from
        v or unobservable at u_c in the open loop G. They are eigenvalues of the closed loop for
        every delay, so they do not enter the margins (see :meth:`rho`); a constraint of a
        closed chain or an unused integrator is one."""
        if hasattr(self, "_fixed"):
            return self._fixed
        G = self.discrete_open_loop()
        fixed = fixed_modes(G.A, G.B, G.C)
        self._fixed = np.array(fixed, dtype=complex)
        return self._fixed

    def _loop_eigs(self, ev: np.ndarray) -> np.ndarray:
        """The eigenvalues of a closed-loop monodromy without the fixed modes."""
        fixed = self.fixed_modes()
        return remove_modes(ev, fixed) if fixed.size else ev

    def monodromy(self, xi: float) -> np.ndarray:
        Phi = None
        for F in self.tick_matrices(xi):
            Phi = F if Phi is None else F @ Phi
        return Phi

    def rho(self, xi: float) -> float:
        """Spectral radius of the closed loop per sample of the element (stable iff < 1)."""
        ev = self._loop_eigs(np.linalg.eigvals(self.monodromy(xi)))
        r = float(np.max(np.abs(ev))) if ev.size else 0.0
        return r ** (self.NE / self.P)

    def poles(self, xi: float) -> np.ndarray:
        """Eigenvalues per sample of the element (z-plane at Ts): those of the monodromy over
        one period, as the NE/P-th power (principal branch) when the period is longer."""
        ev = self._loop_eigs(np.linalg.eigvals(self.monodromy(xi)))
        if self.P == self.NE:
            return ev
        return ev.astype(complex) ** (self.NE / self.P)

    # ---- open loops
    def discrete_open_loop(self) -> control.StateSpace:
        """G from v to u_c without delay, lifted over the period (dt = P h): input the r = P/NE
        held values of v in one period, output u_c at the r samples; r = 1 is the ordinary
        pulse transfer function of the loop. The loop's open loop in negative feedback is -G."""
        import control  # here, not at the top: validate linearises loops without python-control

        xs, zs, hs, nx, nxz, ns = self._index()
        nv = self.nv
        r = self.P // self.NE
        Phi, Gh, Gb, Ga = self._zoh(0.0)
        As = np.eye(ns)
        Bs = np.zeros((ns, r * nv))
        Cs, Ds = [], []
        for k in range(self.P):
            Nd, Uc, hitE = self._phase(k)
            j = k // self.NE
            Vk = np.zeros((nv, ns + r * nv)); Vk[:, ns + j * nv: ns + (j + 1) * nv] = np.eye(nv)
            cur = np.hstack([As, Bs])                  # s_k = As s_0 + Bs V
            SV = np.vstack([cur, Vk])
            if hitE:
                Y = Uc @ SV
                Cs.append(Y[:, :ns]); Ds.append(Y[:, ns:])
            disc = Nd @ SV
            nxt = np.zeros((ns, ns + r * nv))
            nxt[nx:] = disc
            if nx:
                nxt[:nx] = Phi @ cur[:nx] + Gh @ disc[nxz - nx:] + Ga @ Vk
            As, Bs = nxt[:, :ns], nxt[:, ns:]
        return control.ss(As, Bs, np.vstack(Cs), np.vstack(Ds), dt=self.P * self.h)

    def continuous_open_loop(self):
        """(G_c, exact): G_c the continuous system from v to u_c with every discrete block
        replaced by its Tustin equivalent (None if one has no equivalent); ``exact`` is True when
        every discrete block of the loop is static (then the continuous loop is the loop with
        the sampling ignored, the seed's continuous model)."""
        import control

        names = list(self.blocks)
        mats = {}
        exact = True
        for n in names:
            b = self.blocks[n]
            if b.kind == "discrete":
                if b.A.shape[0]:
                    exact = False
                m = tustin_d2c(b.A, b.B, b.C, b.D, b.Ts)
                if m is None:
                    return None, False
                mats[n] = m
            else:
                mats[n] = (b.A, b.B, b.C, b.D)
        nX = sum(m[0].shape[0] for m in mats.values())
        nY = sum(m[2].shape[0] for m in mats.values())
        nU = sum(m[1].shape[1] for m in mats.values())
        A = np.zeros((nX, nX)); B = np.zeros((nX, nU)); C = np.zeros((nY, nX)); D = np.zeros((nY, nU))
        xo = yo = uo = 0
        yoff, uoff = {}, {}
        for n in names:
            a, b_, c, d = mats[n]
            nx_, nu_, ny_ = a.shape[0], b_.shape[1], c.shape[0]
            A[xo:xo + nx_, xo:xo + nx_] = a; B[xo:xo + nx_, uo:uo + nu_] = b_
            C[yo:yo + ny_, xo:xo + nx_] = c; D[yo:yo + ny_, uo:uo + nu_] = d
            yoff[n], uoff[n] = yo, uo
            xo += nx_; yo += ny_; uo += nu_
        E = np.zeros((nU, nY)); Fv = np.zeros((nU, self.nv))
        for n in names:
            b = self.blocks[n]
            for ip, size in b.inputs:
                isl = b.in_slice(ip)
                rows = slice(uoff[n] + isl.start, uoff[n] + isl.stop)
                src = self.system.source.get((n, ip))
                if src == self.break_at:
                    Fv[rows] = np.eye(size)
                elif src is not None and src[0] in self.blocks:
                    osl = self.blocks[src[0]].out_slice(src[1])
                    E[rows, yoff[src[0]] + osl.start: yoff[src[0]] + osl.stop] = np.eye(size)
        M = np.eye(nY) - D @ E
        Minv = np.linalg.inv(M)
        Cy = Minv @ C
        Dy = Minv @ D @ Fv
        Acl = A + B @ E @ Cy
        Bcl = B @ (E @ Dy + Fv)
        s = self.source
        osl = self.blocks[s[0]].out_slice(s[1])
        rows = slice(yoff[s[0]] + osl.start, yoff[s[0]] + osl.stop)
        return control.ss(Acl, Bcl, Cy[rows], Dy[rows]), exact


class _Graph:
    """A directed graph with reachability, for the few queries below (networkx's import costs
    more than a linearisation)."""

    def __init__(self):
        self.succ: dict = {}
        self.pred: dict = {}

    def add_node(self, n) -> None:
        self.succ.setdefault(n, set())
        self.pred.setdefault(n, set())

    def add_edge(self, a, b) -> None:
        self.add_node(a)
        self.add_node(b)
        self.succ[a].add(b)
        self.pred[b].add(a)

    def __contains__(self, n) -> bool:
        return n in self.succ

    @staticmethod
    def _reach(adj: dict, start) -> set:
        seen, todo = set(), list(adj.get(start, ()))
        while todo:
            n = todo.pop()
            if n not in seen:
                seen.add(n)
                todo.extend(adj[n])
        seen.discard(start)  # as networkx: a node is not its own descendant, even on a cycle
        return seen

    def descendants(self, n) -> set:
        return self._reach(self.succ, n)

    def ancestors(self, n) -> set:
        return self._reach(self.pred, n)


def loop_blocks(system, start_consumers: set, end_block: str, exclude: str | None) -> list[str]:
    """Blocks on a path from the consumers of the break to the block producing its input."""
    g = _Graph()
    for n in system.blocks:
        g.add_node(n)
    for (db, _), (sb, _) in system.source.items():
        if exclude is not None and (db == exclude or sb == exclude):
            continue
        g.add_edge(sb, db)
    down = set()
    for c in start_consumers:
        down |= {c} | g.descendants(c)
    up = {end_block} | g.ancestors(end_block)
    keep = down & up
    return [n for n in system.blocks if n in keep]


def _prune_unobservable(b: BlockLinearization, names: list | None = None):
    """The block without the states that reach none of its outputs (structurally, through
    nonzero entries of A and C), and the names of those left out."""
    n = b.A.shape[0]
    if n == 0:
        return b, []
    used = set(np.flatnonzero(np.any(b.C != 0, axis=0)).tolist())
    changed = True
    while changed:
        changed = False
        for j in range(n):
            if j not in used and any(b.A[i, j] != 0 for i in used if i != j):
                used.add(j)
                changed = True
    if len(used) == n:
        return b, []
    keep = sorted(used)
    from dataclasses import replace
    dropped = [(names[j] if names and j < len(names) else f"#{j}") for j in range(n) if j not in used]
    nb = replace(b, A=b.A[np.ix_(keep, keep)], B=b.B[keep], C=b.C[:, keep], x0=b.x0[keep],
                 n0=None if b.n0 is None else b.n0[keep], support=None)
    return nb, dropped


def _active_blocks(system, lins: dict, names: list, consumers: set, end: str, brk: tuple,
                   src: tuple | None = None) -> list[str]:
    """The blocks of ``names`` on a path from the break to the sampled signal ``src`` along
    nonzero Jacobians, on a port-level graph: input -> output port where D is nonzero, input ->
    state where B is, state -> output where C is (a disabled coordinator's inputs do not reach
    its output)."""
    g = _Graph()
    for n in names:
        b = lins[n]
        Cs, Ds, _, Bs = b.support if b.support is not None else (b.C, b.D, b.A, b.B)
        st = (n, "#state")
        if b.A.shape[0]:
            g.add_node(st)
        for p, _ in b.outputs:
            osl = b.out_slice(p)
            g.add_node((n, p))
            if b.A.shape[0] and np.any(Cs[osl]):
                g.add_edge(st, (n, p))
        for ip, _ in b.inputs:
            s_ = system.source.get((n, ip))
            if s_ is None or not (s_ == brk or s_[0] in lins):
                continue
            isl = b.in_slice(ip)
            if b.A.shape[0] and np.any(Bs[:, isl]):
                g.add_edge(s_, st)
            for p, _ in b.outputs:
                if np.any(Ds[b.out_slice(p), isl]):
                    g.add_edge(s_, (n, p))
    if brk not in g or src not in g:
        return []
    keep_nodes = ({brk} | g.descendants(brk)) & ({src} | g.ancestors(src))
    keep = {node[0] for node in keep_nodes if node != brk or node[0] in lins}
    return [n for n in names if n in keep]


def find_break(system, break_at: str | None, loc: SourceLocation | None = None):
    """(element name, (block, port) read by the loop, (block, port) sampled, Ts, is_delay)."""
    blocks = system.blocks
    if break_at is None:
        cds = [n for n, b in blocks.items() if b.LOOP_BREAK]
        if len(cds) != 1:
            raise DiagramError(Problem(loc, "analysis loop: give 'break_at' (a computing_delay block, or a "
                                            "discrete block's output port 'block.port'): the diagram has "
                                            + (f"{len(cds)} computing_delay blocks ({', '.join(cds)})" if cds else
                                               "no computing_delay block")))
        break_at = cds[0]
    name, _, port = str(break_at).partition(".")
    b = blocks.get(name)
    if b is None:
        from ..errors import did_you_mean
        raise DiagramError(Problem(loc, f"analysis loop: 'break_at' names no block '{name}'"
                                        + did_you_mean(name, blocks)))
    if b.LOOP_BREAK:
        if port not in ("", "y"):
            raise DiagramError(Problem(loc, f"analysis loop: break a computing_delay at its output 'y', not '{port}'"))
        src = system.source.get((name, "u"))
        return name, (name, "y"), src, float(b.sample_time), True
    if b.sample_time is None:
        raise DiagramError(Problem(loc, f"analysis loop: 'break_at' must be a computing_delay block or an output of "
                                        f"a discrete block; '{name}' ({b.TYPE}) is continuous"))
    ports = [p.name for p in b.output_ports()]
    if not port:
        if len(ports) != 1:
            raise DiagramError(Problem(loc, f"analysis loop: block '{name}' has outputs {', '.join(ports)}: name one "
                                            f"as '{name}.<port>'"))
        port = ports[0]
    if port not in ports:
        raise DiagramError(Problem(loc, f"analysis loop: block '{name}' has no output '{port}' (its outputs: "
                                        f"{', '.join(ports)})"))
    return name, (name, port), (name, port), float(b.sample_time), False


def linearize_loop(system, lay, op: OperatingPoint, break_at: str | None = None,
                   loc: SourceLocation | None = None, diagram: str = "", overrides: dict | None = None) -> LinearLoop:
    """Linearise the loop of ``system`` through the break element at ``op`` (see the module
    docstring). DiagramError (located at the block, or at ``loc``) when there is no loop through
    the element or a block of it cannot be linearised."""
    element, brk, src, Ts, is_delay = find_break(system, break_at, loc)
    consumers = {db for (db, dp), s in system.source.items() if s == brk}
    if src is None:
        raise DiagramError(Problem(loc, f"analysis loop: the input of '{element}' is not connected"))
    end = src[0]
    names = loop_blocks(system, consumers, end, element if is_delay else None)
    if not is_delay:
        # the element's own block is on the loop when its output comes back to it
        names = [n for n in names] if element in names else []
    if not names or (is_delay and end not in names) or not consumers:
        raise DiagramError(Problem(loc, f"analysis loop: no feedback loop through '{element}': nothing leads from "
                                        f"{brk[0]}.{brk[1]} back to {src[0]}.{src[1]}"))
    cds = [n for n in names if system.blocks[n].LOOP_BREAK]
    if cds:
        raise DiagramError(Problem(loc, f"analysis loop: the computing_delay '{cds[0]}' lies on the loop broken at "
                                        f"{brk[0]}.{brk[1]}: break the loop at it (its switching hold has no "
                                        f"Jacobian)"))
    h = lay.h

    def lin(n, check):
        b = system.blocks[n]
        bloc = system.diagram.block(n).loc
        X = _block_state(b, lay, op.S)
        u = {}
        for p in b.input_ports():
            s = system.source.get((n, p.name))
            u[p.name] = op.values.get(s, np.zeros(p.size)) if s is not None else np.zeros(p.size)
        return linearize_block(b, op.t, X, u, h, bloc, check=check)

    problems = []
    # every block linearised with its one-sided Jacobians; the loop is made of the blocks whose
    # Jacobians (at the point or beside it) carry it -- a disabled coordinator's inputs do not
    # reach its output -- and those must be differentiable at the point
    raw = {}
    for n in names:
        try:
            raw[n] = lin(n, "defer")
        except DiagramError as exc:
            problems.extend(exc.problems)
    if problems:
        raise DiagramError(problems)
    names = _active_blocks(system, raw, names, consumers, end, brk, src)
    if not names:
        raise DiagramError(Problem(loc, f"analysis loop: the loop through '{element}' is open at the operating "
                                        f"point (the Jacobians along it are zero)"))
    problems = [raw[n].problem for n in names if raw[n].problem is not None]
    if problems:
        raise DiagramError(problems)
    lins = {n: raw[n] for n in names}
    notes = []
    for n in names:
        blk = system.blocks[n]
        nX = lins[n].A.shape[0]
        lins[n], dropped = _prune_unobservable(lins[n], _coord_names(blk, nX)[:nX])
        if dropped:
            notes.append(f"{n}: state(s) {', '.join(dropped)} left out: they affect none of the block's outputs "
                         f"(e.g. an integral with ki = 0), so no delay changes them")
    ticks = [round(system.blocks[n].sample_time / h) for n in names if system.blocks[n].sample_time is not None]
    NE = round(Ts / h)
    P = NE
    for t_ in ticks:
        P = P * t_ // math.gcd(P, t_)
    nv = system.blocks[element].port(brk[1], inputs=False).size
    eb = system.blocks[element]
    if is_delay and (eb.p.get("distribution") != "constant" or eb.p.get("loss_count") or eb.p.get("loss_probability")):
        notes.append(f"{element}: its random delay and output losses are not part of the linear model "
                     f"(the delay is the analysed variable xi)")
    return LinearLoop(diagram, system, op, brk, src, element, Ts, h, P, NE, lins, nv, dict(overrides or {}), notes)
