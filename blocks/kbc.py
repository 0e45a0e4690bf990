"""Knowledge-based controller for one system (seed Ch. 3.2-3.4; worst case of Eq. 8.23).

The decision-tree search over the reference correction c runs as a bounded loop unrolled
symbolically; once a stopping rule fires, later iterations are masked with ``if_else``.
:func:`tree_search` is the search itself (usable on ``SX`` and on ``DM`` numbers);
:func:`search_iteration_bound` bounds its iteration count and :func:`eq_8_23` is the seed's
bound for K = 0.5.
"""
from __future__ import annotations

import math

import casadi as ca
import numpy as np

from ..engine.block import MAX_ITERATIONS, MAX_SIZE, Block, Param, Port, register
from ..engine.errors import ParameterError

# Search outcome codes (output port ``status``).
CONVERGED = 0      # |e| <= epsilon
BOUND_HIT = 1      # pushing against a0/b0 (after any allowed expansions): best c
SEARCH_LIMIT = 2   # max_iter iterations without meeting epsilon: best c, K adapted
RESOLUTION = 3     # step |c' - c| <= delta inside the bounds: best c
UNROLL_END = 4     # the unrolled loop ended first (never, if the iteration bound holds)
INACTIVE = 5       # before start_time: c = 0


def eq_8_23(a0: float, b0: float, delta: float) -> int:
    """Seed Eq. 8.23: worst-case iterations n = ceil((ln|a0 - b0| - ln delta) / ln 2 - 1), K = 0.5, c0 = 0."""
    return math.ceil((math.log(abs(a0 - b0)) - math.log(delta)) / math.log(2.0) - 1.0)


def _phase_iterations(first_width: float, K: float, delta: float) -> int:
    """Smallest n >= 1 with (1 - K) * first_width * max(K, 1 - K)^(n - 1) <= delta."""
    step = (1.0 - K) * first_width
    rho = max(K, 1.0 - K)
    n = 1
    while step > delta * (1.0 + 1e-12):
        step *= rho
        n += 1
    return n


def search_iteration_bound(a0: float, b0: float, c0: float, K: float, delta: float,
                           expand: float = 0.0, max_expansions: int = 0) -> int:
    """Worst-case number of iterations of :func:`tree_search` (generalises Eq. 8.23).

    The step of iteration n is (1 - K) times the width of the new interval; the first
    interval is at most max(c0 - a0, b0 - c0) wide and every further split keeps at most the
    fraction max(K, 1 - K), so the resolution rule (step <= delta) fires by iteration n*.
    With K = 0.5 and c0 in the middle this is Eq. 8.23. Each bound expansion starts a new
    phase whose first interval is at most (expand + 1) (b0 - a0) wide.
    """
    n = _phase_iterations(max(c0 - a0, b0 - c0), K, delta)
    for _ in range(max_expansions):
        n += _phase_iterations((expand + 1.0) * (b0 - a0), K, delta)
    return n


def tree_search(predict, target, *, a0, b0, c0, K, epsilon, delta, n_unroll, max_iter,
                direction=1.0, expand=0.0, max_expansions=0):
    """The decision-tree search of Ch. 3.3 for one scalar correction c.

    ``predict(c, i)`` returns the predicted output y^i(k+d|k) for the correction c at
    iteration i (0 = the root); ``target`` is y_d(k+d); the predicted tracking error is
    e = y^ - y_d(k+d). ``direction`` = +1 if the prediction increases with c (the seed's
    rules: e < 0 -> increase c), -1 if it decreases. ``K`` may be symbolic.

    Node ([a, b], c): if e < 0 the child is ([c, b], b - (b - c) K), if e > 0 it is
    ([a, c], a + (c - a) K), the child formula of Theorem 3.1's proof. (The case formula
    printed in Ch. 3.3 and Eq. 5.3, c = b - (b - a) K for e < 0, applied to the node's own
    interval would move c away from the target for K > 0.5; the two agree for K = 0.5.)
    Rules, checked after each new node:
      |e| <= epsilon                              -> stop (CONVERGED);
      step <= delta and the rules still push towards an outer bound a0/b0 that is the end
      of the current interval (the bound-hit rule) -> move that bound by expand (b0 - a0)
      and continue if expansions are left, else stop with the best c (BOUND_HIT);
      (the seed tests |c - b0| < delta; while pushing towards b0, b0 - c' = step K / (1 - K),
      so the two are the same test for K = 0.5 -- the seed's and every bundled diagram's
      value -- and for other K this reading keeps the resolution rule on which the
      iteration bound of Eq. 8.23 rests);
      step <= delta otherwise                      -> stop with the best c (RESOLUTION);
      max_iter iterations done                     -> stop with the best c (SEARCH_LIMIT),
    in this order of precedence (a search that ends by its own rules on its last allowed
    iteration is not a search-limit stop).
    The result is always the evaluated c with the smallest |e| (with |e| <= epsilon this is
    the node where the search stopped). Returns a dict of expressions: ``c``, ``e`` (its
    predicted error), ``iterations``, ``status`` and ``trace`` (the list of (c, active) per
    unrolled iteration, for tests).
    """
    width0 = b0 - a0
    c = ca.DM(c0) if isinstance(c0, (int, float)) else c0
    e = predict(c, 0) - target
    done = ca.fabs(e) <= epsilon
    # the state [a, b, c, e, best c, best e, lo, hi, lo end, hi end, n, n_exp, status, done]
    S = ca.vertcat(a0, b0, c, e, c, e, a0, b0, 1, 1, 0, 0, ca.if_else(done, CONVERGED, UNROLL_END), done)
    P = ca.vertcat(direction, K, epsilon, delta, max_iter, expand * width0, max_expansions)
    advance, settle = _search_steps(max_expansions > 0)
    trace = []
    for i in range(1, n_unroll + 1):
        moved = advance(S, P)
        e_new = predict(moved[0], i) - target
        active = ca.logic_not(S[13])
        S = settle(S, P, moved, e_new)
        trace.append((S[2], active))
    return {"c": S[4], "e": S[5], "iterations": S[10], "status": S[12], "trace": trace}


_STEPS: dict = {}


def _search_steps(expanding: bool) -> tuple[ca.Function, ca.Function]:
    """One iteration of :func:`tree_search` as two CasADi functions, built once per process:
    ``advance(S, P)`` -> [c', a', b', lo end', hi end', step] (the child node) and
    ``settle(S, P, moved, e')`` -> the next state once the child's error e' is predicted.
    S is the 14-element search state, P = [direction, K, epsilon, delta, max_iter,
    expand (b0 - a0), max_expansions]. Calling them on symbols writes the same expressions
    as spelling the rules out at every iteration, at a fraction of the Python work.
    ``expanding``: whether bound expansions are allowed (else their terms are left out)."""
    if expanding in _STEPS:
        return _STEPS[expanding]
    S, P, moved, e_new = ca.SX.sym("S", 14), ca.SX.sym("P", 7), ca.SX.sym("moved", 6), ca.SX.sym("e_new")
    a, b, c, e, best_c, best_e, lo, hi, lo_end, hi_end, n, n_exp, status, done = ca.vertsplit(S)
    direction, K, epsilon, delta, max_iter, grow, max_expansions = ca.vertsplit(P)
    up = direction * e < 0
    c_new = ca.if_else(up, b - (b - c) * K, a + (c - a) * K)
    advance = ca.Function("tree_advance", [S, P],
                          [ca.vertcat(c_new, ca.if_else(up, c, a), ca.if_else(up, b, c), ca.if_else(up, 0, lo_end),
                                      ca.if_else(up, hi_end, 0), ca.fabs(c_new - c))])
    c_new, a_new, b_new, lo_end_new, hi_end_new, step = ca.vertsplit(moved)
    active = ca.logic_not(done)
    n_new = n + 1
    better = ca.fabs(e_new) < ca.fabs(best_e)
    conv = ca.fabs(e_new) <= epsilon
    small = step <= delta
    up_next = direction * e_new < 0
    against = ca.logic_or(ca.logic_and(up_next, hi_end_new), ca.logic_and(ca.logic_not(up_next), lo_end_new))
    bound_hit = ca.logic_and(ca.logic_and(ca.logic_not(conv), small), against)
    limit = n_new >= max_iter
    if expanding:
        can = ca.logic_and(bound_hit, n_exp < max_expansions)
        grow_hi = ca.logic_and(can, up_next)
        grow_lo = ca.logic_and(can, ca.logic_not(up_next))
        hi_new = ca.if_else(grow_hi, hi + grow, hi)
        lo_new = ca.if_else(grow_lo, lo - grow, lo)
        b_new = ca.if_else(grow_hi, hi_new, b_new)
        a_new = ca.if_else(grow_lo, lo_new, a_new)
        n_exp_new = n_exp + ca.if_else(can, 1, 0)
        stop_small = ca.logic_and(small, ca.logic_not(can))
        hit = ca.logic_and(bound_hit, ca.logic_not(can))
    else:
        hi_new, lo_new, n_exp_new = hi, lo, n_exp
        stop_small, hit = small, bound_hit
    done_new = ca.logic_or(ca.logic_or(conv, stop_small), limit)
    status_new = ca.if_else(conv, CONVERGED,
                            ca.if_else(hit, BOUND_HIT,
                                       ca.if_else(stop_small, RESOLUTION,
                                                  ca.if_else(limit, SEARCH_LIMIT, UNROLL_END))))

    def sel(new, old):
        return ca.if_else(active, new, old)

    nxt = ca.vertcat(sel(a_new, a), sel(b_new, b), sel(c_new, c), sel(e_new, e),
                     sel(ca.if_else(better, c_new, best_c), best_c), sel(ca.if_else(better, e_new, best_e), best_e),
                     sel(lo_new, lo), sel(hi_new, hi), sel(lo_end_new, lo_end), sel(hi_end_new, hi_end),
                     sel(n_new, n), sel(n_exp_new, n_exp), sel(status_new, status), ca.logic_or(done, done_new))
    settle = ca.Function("tree_settle", [S, P, moved, e_new], [nxt])
    _STEPS[expanding] = (advance, settle)
    return _STEPS[expanding]


@register
class KnowledgeBasedController(Block):
    """Knowledge-based controller for one system (seed Ch. 3.2-3.4, Eq. 3.14, 3.16; Eq. 8.23).

    At every sample it searches the correction c of the reference, y_r(k) = y_d(k) + c, with
    the decision tree of :func:`tree_search` (root ([a0, b0], c0), weighting ``K``,
    tolerance ``epsilon`` on the predicted tracking error e = y^(k+d|k) - y_d(k+d), Eq. 3.16),
    fed by a predictor block (horizon d set there). Predictions of candidates:
      ``prediction = "ratio"`` (Eq. 3.14): y^i = y^0 (y_d(k) + c) / y_d(k) K_m for i >= 1,
          the root without K_m (y_d(k) is kept at least ``ratio_floor`` away from 0);
      ``prediction = "affine"``: y^i = y^0 + g c with g the predictor's sensitivity (port
          ``gain``), exact for a linear subsystem.
    ``direction``: how the prediction responds to c, ``increasing`` (the seed's rules: e < 0
    -> increase c) or ``decreasing``; with ``affine``, ``from_gain`` takes the sign of g at
    each sample (g < 0 happens, e.g. the impulse response of an oscillatory loop at an even
    horizon), so the search never runs away from the target.
    Bound-hit rule: ``on_bound = "expand"`` moves a0 or b0 outwards by ``expand`` (b0 - a0)
    (at most ``max_expansions`` times per search) and continues, ``"stop"`` takes the best c.
    Search-limit rule (T_max of Ch. 3.3 as an iteration count ``max_iter``): stop with the
    best c and move K towards 0.5 by K <- 0.5 + (K - 0.5)(1 - ``k_adapt``); K is then
    discrete state. The unrolled loop length is min(max_iter, search_iteration_bound(...)).
    Before ``start_time`` the controller passes y_d through (c = 0), e.g. while a
    self-tuning predictor settles.

    Channels: ``size`` independent searches (one per element). Ports (size ``size``):
      in  ``y_d`` (y_d(k)), ``y_d_ahead`` (y_d(k+d)), ``y_hat0`` (y^0(k+d|k) for y_r = y_d),
          ``gain`` (only with ``affine``);
      out ``y_r`` (y_d + c), ``c``, ``iterations``, ``status`` (0 converged, 1 bound hit,
          2 search limit, 3 resolution, 4 loop end, 5 inactive), ``e_hat`` (predicted error
          of the chosen c).
    Units: those of y. Discrete; sample time = the block's ``sample_time``.
    """

    TYPE = "kbc"
    TIME_DOMAIN = "discrete"
    PARAMS = (
        Param("a0", "float", doc="lower bound of the correction c"),
        Param("b0", "float", doc="upper bound of the correction c"),
        Param("c0", "float", 0.0, doc="root correction, a0 < c0 < b0"),
        Param("K", "float", 0.5, doc="weighting factor of the split, 0 < K < 1 (0.5: bisection)"),
        Param("epsilon", "float", doc="tolerance on the predicted tracking error (Eq. 3.16)"),
        Param("delta", "float", doc="resolution of c: a step <= delta ends the search (Eq. 8.23's delta)"),
        Param("max_iter", "int", 50, doc="iterations allowed per sample (the search-time limit T_max)", minimum=1, maximum=MAX_ITERATIONS),
        Param("k_adapt", "float", 0.0, doc="fraction by which K moves towards 0.5 after a search-limit stop"),
        Param("on_bound", "str", "stop", doc="when the search reaches a bound: take the best node, or expand the bounds", choices=("stop", "expand")),
        Param("expand", "float", 1.0, doc="bound expansion as a multiple of b0 - a0", minimum=0.0),
        Param("max_expansions", "int", 1, doc="bound expansions allowed per search", minimum=0, maximum=MAX_ITERATIONS),
        Param("prediction", "str", "ratio", doc="how a candidate correction is predicted (Eq. 3.14 ratio, or affine in c)", choices=("ratio", "affine")),
        Param("K_m", "float", 1.0, doc="gain factor of Eq. 3.14 (ratio prediction)"),
        Param("ratio_floor", "float", 1e-6, doc="smallest |y_d| used in Eq. 3.14's division", minimum=0.0),
        Param("direction", "str", "increasing", doc="how the output responds to c",
              choices=("increasing", "decreasing", "from_gain")),
        Param("start_time", "float", 0.0, doc="no correction before this time", unit="s"),
        Param("size", "int", 1, doc="number of independent channels", minimum=1, maximum=MAX_SIZE),
    )

    def setup(self):
        p = self.p
        a0, b0, c0, K = p["a0"], p["b0"], p["c0"], p["K"]
        if not a0 < b0:
            raise ParameterError(f"parameter 'b0' must exceed a0 = {a0}, got {b0}", "b0")
        if not a0 < c0 < b0:
            raise ParameterError(f"parameter 'c0' must lie strictly between a0 and b0, got {c0}", "c0")
        if not 0.0 < K < 1.0:
            raise ParameterError(f"parameter 'K' must satisfy 0 < K < 1, got {K}", "K")
        if not p["epsilon"] > 0.0:
            raise ParameterError(f"parameter 'epsilon' must be > 0, got {p['epsilon']}", "epsilon")
        if not p["delta"] > 0.0:
            raise ParameterError(f"parameter 'delta' must be > 0, got {p['delta']}", "delta")
        if not 0.0 <= p["k_adapt"] <= 1.0:
            raise ParameterError(f"parameter 'k_adapt' must lie in [0, 1], got {p['k_adapt']}", "k_adapt")
        if p["direction"] == "from_gain" and p["prediction"] != "affine":
            raise ParameterError("parameter 'direction': 'from_gain' needs prediction: affine (the gain port)",
                                 "direction")
        self.max_exp = p["max_expansions"] if p["on_bound"] == "expand" else 0
        # K only moves towards 0.5, along K_j = 0.5 + (K - 0.5)(1 - k_adapt)^j: bound over all of them.
        bound, Kj = 0, K
        for _ in range(10000):
            bound = max(bound, search_iteration_bound(a0, b0, c0, Kj, p["delta"], p["expand"], self.max_exp))
            if p["k_adapt"] == 0.0 or abs(Kj - 0.5) < 1e-12:
                break
            Kj = 0.5 + (Kj - 0.5) * (1.0 - p["k_adapt"])
        self.iteration_bound = bound
        self.n_unroll = min(p["max_iter"], bound)
        self.n = p["size"]
        self.n_dstate = self.n if p["k_adapt"] > 0.0 else 0

    def search_iterations(self):
        """One search per channel from [a0, b0] to c0 (notes: bound expansions, K adaptation);
        ``unrolled_per_search`` = min(max_iter, bound), ``per_sample`` that times ``size``."""
        p = self.p
        note = ""
        if self.max_exp:
            note = f"plus {self.max_exp} bound expansion(s) in the block's bound"
        if p.get("k_adapt", 0.0):
            note = (note + "; " if note else "") + "K adaptation: the block bounds every K it may reach"
        n_unroll = int(self.n_unroll)
        return {"searches": (("each channel", float(p["a0"]), float(p["b0"]), float(p["c0"]), note),),
                "K": float(p["K"]), "delta": float(p["delta"]), "unrolled_per_search": n_unroll,
                "per_sample": n_unroll * int(p["size"]), "max_iter": int(p["max_iter"])}

    def input_ports(self):
        ports = [Port("y_d", self.n), Port("y_d_ahead", self.n), Port("y_hat0", self.n)]
        if self.p["prediction"] == "affine":
            ports.append(Port("gain", self.n))
        return tuple(ports)

    def output_ports(self):
        n = self.n
        return (Port("y_r", n), Port("c", n), Port("iterations", n), Port("status", n), Port("e_hat", n))

    def initial_dstate(self):
        return np.full(self.n_dstate, self.p["K"])

    def _search(self, ctx):
        p = self.p
        u = ctx.u
        out = []
        for ch in range(self.n):
            yd, target, y0 = u["y_d"][ch], u["y_d_ahead"][ch], u["y_hat0"][ch]
            K = ctx.z[ch] if self.n_dstate else p["K"]
            if p["prediction"] == "affine":
                g = u["gain"][ch]

                def predict(c, i, y0=y0, g=g):
                    return y0 + g * c
            else:
                floor = p["ratio_floor"]
                yd_safe = ca.if_else(ca.fabs(yd) < floor, ca.if_else(yd < 0, -floor, floor), yd)

                def predict(c, i, y0=y0, yd=yd, yd_safe=yd_safe):
                    if i == 0 and p["c0"] == 0.0:
                        return y0
                    ratio = y0 * (yd + c) / yd_safe
                    return ratio if i == 0 else ratio * p["K_m"]
            if p["direction"] == "from_gain":
                direction = ca.if_else(u["gain"][ch] < 0, -1.0, 1.0)
            else:
                direction = 1.0 if p["direction"] == "increasing" else -1.0
            r = tree_search(predict, target, a0=p["a0"], b0=p["b0"], c0=p["c0"], K=K,
                            epsilon=p["epsilon"], delta=p["delta"], n_unroll=self.n_unroll,
                            max_iter=p["max_iter"], direction=direction,
                            expand=p["expand"], max_expansions=self.max_exp)
            on = ctx.t >= p["start_time"]
            r["c"] = ca.if_else(on, r["c"], 0)
            r["e"] = ca.if_else(on, r["e"], predict(ca.DM(0), 0) - target)
            r["iterations"] = ca.if_else(on, r["iterations"], 0)
            r["status"] = ca.if_else(on, r["status"], INACTIVE)
            r["K"] = K
            out.append(r)
        return out

    def outputs(self, ctx):
        rs = self._search(ctx)
        c = ca.vertcat(*[r["c"] for r in rs])
        return {
            "y_r": ctx.u["y_d"] + c,
            "c": c,
            "iterations": ca.vertcat(*[r["iterations"] for r in rs]),
            "status": ca.vertcat(*[r["status"] for r in rs]),
            "e_hat": ca.vertcat(*[r["e"] for r in rs]),
        }

    def update(self, ctx):
        kap = self.p["k_adapt"]
        parts = []
        for r in self._search(ctx):
            K = r["K"]
            parts.append(ca.if_else(r["status"] == SEARCH_LIMIT, 0.5 + (K - 0.5) * (1.0 - kap), K))
        return ca.vertcat(*parts)
