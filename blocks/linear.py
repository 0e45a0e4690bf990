"""Linear dynamic blocks: discrete and continuous transfer functions and state-space models,
the seed's ARMAX plant (Eq. 3.9 / 7.21), and pure delays.

Conventions shared by the discrete blocks: at sample hit k the block computes y(k) from its
state z(k) and (where there is feedthrough) u(k), the engine holds y(k) until the next hit,
then the state advances to z(k+1). Before k = 0 every signal is at its initial value (zero
unless a parameter says otherwise).
"""
from __future__ import annotations

import casadi as ca
import numpy as np

from ..engine.block import MAX_DELAY_SAMPLES, MAX_LINEAR_ORDER, MAX_SIZE, Block, Param, Port, register
from ..engine.errors import ParameterError


# -- helpers ----------------------------------------------------------------------------------
def _finite(name: str, arr: np.ndarray) -> np.ndarray:
    if not np.all(np.isfinite(arr)):
        raise ParameterError(f"parameter '{name}' must contain finite numbers only", name)
    return arr


def _dot(coeffs: np.ndarray, x):
    """Row-vector ``coeffs`` times column ``x`` (a 1x1 result); ``coeffs`` may be empty."""
    if len(coeffs) == 0:
        return ca.DM.zeros(1, 1)
    return ca.mtimes(ca.DM(np.asarray(coeffs, dtype=float)).T, x)


def _shift_in(new, buf, keep: int):
    """Return [new; buf[0:keep]] (a shift register whose newest element is first)."""
    if keep <= 0:
        return new
    return ca.vertcat(new, buf[0:keep])


def _strip_leading_zeros(name: str, c: np.ndarray) -> np.ndarray:
    nz = np.flatnonzero(c)
    if nz.size == 0:
        raise ParameterError(f"parameter '{name}' must have a nonzero coefficient", name)
    return c[nz[0]:]


def _broadcast(name: str, value: np.ndarray, size: int) -> np.ndarray:
    v = np.asarray(value, dtype=float).ravel()
    if v.size == 1:
        return np.full(size, float(v[0]))
    if v.size != size:
        raise ParameterError(
            f"parameter '{name}' must be a number or a list of {size} numbers, got {v.size}", name
        )
    return v


def _check_state_space(p: dict) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Validate A, B, C, D, x0 of a state-space block; return them as float arrays."""
    A = _finite("A", p["A"])
    n = A.shape[0]
    if A.shape != (n, n) or n == 0:
        raise ParameterError(f"parameter 'A' must be a square n x n matrix (n >= 1), got {A.shape[0]}x{A.shape[1]}", "A")
    B = _finite("B", p["B"])
    if B.shape[0] != n:
        hint = " (write a column as [[b1], [b2], ...])" if B.shape[0] == 1 and B.shape[1] == n else ""
        raise ParameterError(
            f"parameter 'B' must have {n} rows to match A ({n}x{n}), got {B.shape[0]}x{B.shape[1]}{hint}", "B"
        )
    m = B.shape[1]
    C = _finite("C", p["C"])
    if C.shape[1] != n:
        raise ParameterError(
            f"parameter 'C' must have {n} columns to match A ({n}x{n}), got {C.shape[0]}x{C.shape[1]}", "C"
        )
    q = C.shape[0]
    if p["D"] is None:
        D = np.zeros((q, m))
    else:
        D = _finite("D", p["D"])
        if D.shape != (q, m):
            raise ParameterError(
                f"parameter 'D' must be {q}x{m} (outputs of C x inputs of B), got {D.shape[0]}x{D.shape[1]}", "D"
            )
    if p["x0"] is None:
        x0 = np.zeros(n)
    else:
        x0 = _finite("x0", np.asarray(p["x0"], dtype=float).ravel())
        if x0.size != n:
            raise ParameterError(f"parameter 'x0' must have {n} elements (the order of A), got {x0.size}", "x0")
    return A, B, C, D, x0


_SS_PARAMS = (
    Param("A", "matrix", doc="n x n state matrix", max_length=MAX_LINEAR_ORDER),
    Param("B", "matrix", doc="n x m input matrix", max_length=MAX_LINEAR_ORDER),
    Param("C", "matrix", doc="p x n output matrix", max_length=MAX_LINEAR_ORDER),
    Param("D", "matrix", None, doc="p x m feedthrough matrix (default zeros)", max_length=MAX_LINEAR_ORDER),
    Param("x0", "vector", None, doc="initial state, n elements (default zeros)"),
)


# -- discrete ---------------------------------------------------------------------------------
@register
class DiscreteTransferFunction(Block):
    """SISO discrete transfer function in powers of z^-1.

        H(z) = (num[0] + num[1] z^-1 + ... + num[M] z^-M) / (den[0] + den[1] z^-1 + ... + den[N] z^-N)

    i.e. the difference equation den[0] y(k) + den[1] y(k-1) + ... = num[0] u(k) + num[1] u(k-1) + ...
    ``den[0]`` must be nonzero; both lists are divided by it. Realised in direct form II
    (controllable canonical form): with n = max(M, N) and d = den / den[0],

        w(k) = u(k) - sum_{i=1..n} d[i] w(k-i),   y(k) = sum_{i=0..n} num[i] w(k-i),

    state z(k) = [w(k-1), ..., w(k-n)]. Direct feedthrough u -> y exactly when num[0] != 0.
    ``initial_input`` u0 starts the state at the equilibrium of a constant input u0 (zero by
    default; then y = H(1) u0 from k = 0; impossible when H has a pole at z = 1 and u0 != 0).

    Ports: in ``u`` (1), out ``y`` (1). Discrete; sample time = the block's ``sample_time``.
    """

    TYPE = "discrete_tf"
    TIME_DOMAIN = "discrete"
    PARAMS = (
        Param("num", "vector", doc="numerator coefficients of 1, z^-1, z^-2, ...", max_length=MAX_LINEAR_ORDER + 1),
        Param("den", "vector", doc="denominator coefficients of 1, z^-1, z^-2, ... (den[0] != 0)", max_length=MAX_LINEAR_ORDER + 1),
        Param("initial_input", "float", 0.0, doc="constant input whose equilibrium is the initial state"),
    )

    def setup(self):
        num = _finite("num", self.p["num"])
        den = _finite("den", self.p["den"])
        if den[0] == 0.0:
            raise ParameterError("parameter 'den' must have a nonzero first coefficient den[0] (the z^0 term)", "den")
        n = max(len(num), len(den)) - 1
        nn = np.zeros(n + 1)
        dd = np.zeros(n + 1)
        nn[: len(num)] = num
        dd[: len(den)] = den
        nn, dd = nn / dd[0], dd / dd[0]
        while n > 0 and nn[n] == 0.0 and dd[n] == 0.0:  # common trailing zeros add no dynamics
            n -= 1
        self.num_c, self.den_c, self.order = nn[: n + 1], dd[: n + 1], n
        self.n_dstate = n
        u0 = self.p["initial_input"]
        dc = float(np.sum(self.den_c))
        if u0 != 0.0 and dc == 0.0:
            raise ParameterError(
                "parameter 'initial_input' must be 0: the transfer function has a pole at z = 1, "
                "so a constant input has no equilibrium", "initial_input")
        self._z0 = np.full(n, u0 / dc if u0 != 0.0 else 0.0)

    def input_ports(self):
        return (Port("u", 1),)

    def output_ports(self):
        return (Port("y", 1),)

    def initial_dstate(self):
        return self._z0.copy()

    def _w(self, ctx):
        return ctx.u["u"] - _dot(self.den_c[1:], ctx.z)

    def outputs(self, ctx):
        u = ctx.u["u"]
        if self.order == 0:
            return {"y": self.num_c[0] * u}
        return {"y": self.num_c[0] * self._w(ctx) + _dot(self.num_c[1:], ctx.z)}

    def update(self, ctx):
        return _shift_in(self._w(ctx), ctx.z, self.order - 1)


@register
class DiscreteStateSpace(Block):
    """Discrete MIMO state space: x(k+1) = A x(k) + B u(k),  y(k) = C x(k) + D u(k).

    Ports: in ``u`` (m = columns of B), out ``y`` (p = rows of C). State x (n = order of A),
    x(0) = ``x0``. Direct feedthrough exactly where D is nonzero. Discrete; sample time = the
    block's ``sample_time``.
    """

    TYPE = "discrete_ss"
    TIME_DOMAIN = "discrete"
    PARAMS = _SS_PARAMS

    def setup(self):
        self.A, self.B, self.C, self.D, self.x0 = _check_state_space(self.p)
        self.n_dstate = self.A.shape[0]

    def input_ports(self):
        return (Port("u", self.B.shape[1]),)

    def output_ports(self):
        return (Port("y", self.C.shape[0]),)

    def initial_dstate(self):
        return self.x0.copy()

    def outputs(self, ctx):
        return {"y": ca.mtimes(ca.DM(self.C), ctx.z) + ca.mtimes(ca.DM(self.D), ctx.u["u"])}

    def update(self, ctx):
        return ca.mtimes(ca.DM(self.A), ctx.z) + ca.mtimes(ca.DM(self.B), ctx.u["u"])


@register
class Armax(Block):
    """SISO ARMAX plant with coloured noise, seed Eq. (7.21) (and the plant form of Eq. 3.9):

        A(z^-1) y(k) = B(z^-1) u(k - d) + C(z^-1) xi(k)

    with the lists mapping to polynomials as
        A = a[0] + a[1] z^-1 + ... + a[na] z^-na        (a[0] must be 1)
        B = b[0] z^-1 + b[1] z^-2 + ... + b[nb-1] z^-nb  (b[0] is the seed's b1: B starts at z^-1)
        C = c[0] + c[1] z^-1 + ... + c[nc] z^-nc        (c[0] must be 1)
    and d = ``delay`` >= 0 samples, so

        y(k) = -sum_{i>=1} a[i] y(k-i) + sum_{j=1..nb} b[j-1] u(k-d-j) + n(k),
        n(k) = C(z^-1) xi(k) = xi(k) + sum_{i>=1} c[i] xi(k-i),   xi(k) = sqrt(R) w(k),

    w(k) a standard normal draw (``n_noise`` = 1), R = ``noise_variance``. The seed's boiler
    (Eq. 7.21) is a = [1, a1, a2], b = [b1, b2], c = [1, c1, c2], delay = d0 = 18, Ts = 8 s.
    A B(z^-1) with a z^0 term b0 and delay d0 >= 1 (Eq. 3.9's form) is the same model with
    b = [b0, b1, ...] and delay = d0 - 1.

    y(k) does not depend on u(k) (strictly proper). State: [y(k-1..k-na), u(k-1..k-d-nb),
    xi(k-1..k-nc)]. ``initial_input`` u0 fills the past inputs with u0 and the past outputs with
    the equilibrium B(1)/A(1) u0; past noise is zero.

    Ports: in ``u`` (1); out ``y`` (1), ``noise`` (1: n(k), the coloured noise of the seed's
    Fig. 7.8). Discrete; sample time = the block's ``sample_time`` (seed: 8 s).
    """

    TYPE = "armax"
    TIME_DOMAIN = "discrete"
    PARAMS = (
        Param("a", "vector", doc="coefficients of A(z^-1) = a[0] + a[1] z^-1 + ..., a[0] = 1", max_length=MAX_LINEAR_ORDER + 1),
        Param("b", "vector", doc="coefficients of B(z^-1) = b[0] z^-1 + b[1] z^-2 + ... (starts at z^-1)", max_length=MAX_LINEAR_ORDER + 1),
        Param("c", "vector", [1.0], doc="coefficients of C(z^-1) = c[0] + c[1] z^-1 + ..., c[0] = 1", max_length=MAX_LINEAR_ORDER + 1),
        Param("delay", "int", 0, doc="pure input delay d in samples (seed d0)", minimum=0, maximum=MAX_DELAY_SAMPLES),
        Param("noise_variance", "float", 0.0, doc="variance R of the white noise xi", minimum=0.0),
        Param("initial_input", "float", 0.0, doc="constant past input; past outputs at its equilibrium"),
    )

    def setup(self):
        a = _finite("a", self.p["a"])
        b = _finite("b", self.p["b"])
        c = _finite("c", self.p["c"])
        if a[0] != 1.0:
            raise ParameterError(f"parameter 'a' must start with 1 (A(z^-1) is monic), got a[0] = {a[0]}", "a")
        if c[0] != 1.0:
            raise ParameterError(f"parameter 'c' must start with 1 (C(z^-1) is monic), got c[0] = {c[0]}", "c")
        self.a, self.b, self.c = a, b, c
        self.na, self.nb, self.nc = len(a) - 1, len(b), len(c) - 1
        self.d = self.p["delay"]
        self.nu = self.d + self.nb
        self.n_dstate = self.na + self.nu + self.nc
        self.n_noise = 1
        u0 = self.p["initial_input"]
        a1 = float(np.sum(a))
        if u0 != 0.0 and a1 == 0.0:
            raise ParameterError(
                "parameter 'initial_input' must be 0: A(1) = 0 (integrating plant), a constant input "
                "has no equilibrium", "initial_input")
        y0 = float(np.sum(b)) / a1 * u0 if u0 != 0.0 else 0.0
        self._z0 = np.concatenate([np.full(self.na, y0), np.full(self.nu, u0), np.zeros(self.nc)])

    def input_ports(self):
        return (Port("u", 1),)

    def output_ports(self):
        return (Port("y", 1), Port("noise", 1))

    def initial_dstate(self):
        return self._z0.copy()

    def _split(self, z):
        ys = z[0:self.na]
        us = z[self.na:self.na + self.nu]
        xs = z[self.na + self.nu:self.n_dstate]
        return ys, us, xs

    def _compute(self, ctx):
        ys, us, xs = self._split(ctx.z)
        xi = np.sqrt(self.p["noise_variance"]) * ctx.w[0]
        noise = xi + _dot(self.c[1:], xs)
        # us[i] = u(k-1-i): u(k-d-j), j = 1..nb, sits at index d + j - 1.
        forced = _dot(self.b, us[self.d:self.nu]) if self.nb else ca.DM.zeros(1, 1)
        y = -_dot(self.a[1:], ys) + forced + noise
        return y, noise, xi

    def outputs(self, ctx):
        y, noise, _ = self._compute(ctx)
        return {"y": y, "noise": noise}

    def update(self, ctx):
        y, _, xi = self._compute(ctx)
        ys, us, xs = self._split(ctx.z)
        parts = []
        if self.na:
            parts.append(_shift_in(y, ys, self.na - 1))
        if self.nu:
            parts.append(_shift_in(ctx.u["u"], us, self.nu - 1))
        if self.nc:
            parts.append(_shift_in(xi, xs, self.nc - 1))
        return ca.vertcat(*parts)


@register
class UnitDelay(Block):
    """y(k) = u(k-1), y(0) = ``initial``.

    Ports: in ``u``, out ``y``, both of size ``size`` (default: the length of ``initial``).
    ``initial`` is a number (all elements) or a list of ``size`` numbers. No feedthrough.
    Discrete; sample time = the block's ``sample_time``.
    """

    TYPE = "unit_delay"
    UNIT_PRESERVING = True  # y is in the unit of its inputs
    TIME_DOMAIN = "discrete"
    PARAMS = (
        Param("initial", "vector", 0.0, doc="output before the first input arrives"),
        Param("size", "int", None, doc="port size (default: length of initial)", minimum=1, maximum=MAX_SIZE),
    )

    def setup(self):
        init = np.asarray(self.p["initial"], dtype=float).ravel()
        self.m = self.p["size"] if self.p["size"] is not None else init.size
        self.z0 = _finite("initial", _broadcast("initial", init, self.m))
        self.n_dstate = self.m

    def input_ports(self):
        return (Port("u", self.m),)

    def output_ports(self):
        return (Port("y", self.m),)

    def initial_dstate(self):
        return self.z0.copy()

    def outputs(self, ctx):
        return {"y": ctx.z}

    def update(self, ctx):
        return ctx.u["u"]


@register
class Delay(Block):
    """Pure delay of n samples: y(k) = u(k-n), with y(k) = ``initial`` for k < n.

    n = 0 is a direct feedthrough y(k) = u(k). Ports: in ``u``, out ``y``, both of size ``size``
    (default: the length of ``initial``). State: [u(k-1); ...; u(k-n)] (n * size elements).
    Discrete; sample time = the block's ``sample_time``.
    """

    TYPE = "delay"
    UNIT_PRESERVING = True  # y is in the unit of its inputs
    TIME_DOMAIN = "discrete"
    PARAMS = (
        Param("n", "int", doc="delay in samples", minimum=0, maximum=MAX_DELAY_SAMPLES),
        Param("initial", "vector", 0.0, doc="output during the first n samples"),
        Param("size", "int", None, doc="port size (default: length of initial)", minimum=1, maximum=MAX_SIZE),
    )

    def setup(self):
        init = np.asarray(self.p["initial"], dtype=float).ravel()
        self.m = self.p["size"] if self.p["size"] is not None else init.size
        self.init = _finite("initial", _broadcast("initial", init, self.m))
        self.n = self.p["n"]
        self.n_dstate = self.n * self.m

    def input_ports(self):
        return (Port("u", self.m),)

    def output_ports(self):
        return (Port("y", self.m),)

    def initial_dstate(self):
        return np.tile(self.init, self.n)

    def outputs(self, ctx):
        if self.n == 0:
            return {"y": ctx.u["u"]}
        return {"y": ctx.z[(self.n - 1) * self.m:self.n * self.m]}

    def update(self, ctx):
        return _shift_in(ctx.u["u"], ctx.z, (self.n - 1) * self.m)


# -- continuous -------------------------------------------------------------------------------
@register
class StateSpace(Block):
    """Continuous MIMO state space: dx/dt = A x + B u,  y = C x + D u,  x(0) = ``x0``.

    Ports: in ``u`` (m = columns of B), out ``y`` (p = rows of C). Continuous state x (n =
    order of A). Direct feedthrough exactly where D is nonzero. Continuous (no sample time).
    """

    TYPE = "state_space"
    TIME_DOMAIN = "continuous"
    PARAMS = _SS_PARAMS

    def setup(self):
        self.A, self.B, self.C, self.D, self.x0 = _check_state_space(self.p)
        self.n_cstate = self.A.shape[0]

    def input_ports(self):
        return (Port("u", self.B.shape[1]),)

    def output_ports(self):
        return (Port("y", self.C.shape[0]),)

    def initial_cstate(self):
        return self.x0.copy()

    def outputs(self, ctx):
        return {"y": ca.mtimes(ca.DM(self.C), ctx.x) + ca.mtimes(ca.DM(self.D), ctx.u["u"])}

    def derivatives(self, ctx):
        return ca.mtimes(ca.DM(self.A), ctx.x) + ca.mtimes(ca.DM(self.B), ctx.u["u"])


@register
class TransferFunction(Block):
    """SISO continuous transfer function in powers of s, highest first:

        H(s) = (num[0] s^M + ... + num[M]) / (den[0] s^N + ... + den[N]),   M <= N (proper).

    Leading zeros are ignored; improper H (M > N after that) is rejected. Realised in
    controllable canonical form (the form of scipy.signal.tf2ss): with den monic,
    a = den[1:], b = num padded to N + 1 coefficients,

        dx/dt = [[-a], [I 0]] x + e1 u,   y = (b[1:] - b[0] a) x + b[0] u.

    ``initial_input`` u0 starts x at the equilibrium of a constant input u0 (zero by default;
    impossible for u0 != 0 when H has a pole at s = 0). Ports: in ``u`` (1), out ``y`` (1).
    Continuous (no sample time).
    """

    TYPE = "transfer_function"
    TIME_DOMAIN = "continuous"
    PARAMS = (
        Param("num", "vector", doc="numerator coefficients, highest power of s first", max_length=MAX_LINEAR_ORDER + 1),
        Param("den", "vector", doc="denominator coefficients, highest power of s first", max_length=MAX_LINEAR_ORDER + 1),
        Param("initial_input", "float", 0.0, doc="constant input whose equilibrium is the initial state"),
    )

    def setup(self):
        num = _strip_leading_zeros("num", _finite("num", self.p["num"])) if np.any(self.p["num"]) else np.zeros(1)
        den = _strip_leading_zeros("den", _finite("den", self.p["den"]))
        if len(num) > len(den):
            raise ParameterError(
                f"parameter 'num' has degree {len(num) - 1} > degree {len(den) - 1} of 'den': the transfer "
                "function is improper (not realisable)", "num")
        n = len(den) - 1
        a = den[1:] / den[0]
        b = np.zeros(n + 1)
        b[n + 1 - len(num):] = num / den[0]
        A = np.zeros((n, n))
        if n:
            A[0, :] = -a
            A[1:, :-1] = np.eye(n - 1)
        B = np.zeros((n, 1))
        if n:
            B[0, 0] = 1.0
        self.A, self.B = A, B
        self.C = (b[1:] - b[0] * a).reshape(1, n)
        self.D = np.array([[b[0]]])
        self.n_cstate = n
        u0 = self.p["initial_input"]
        self._x0 = np.zeros(n)
        if u0 != 0.0 and n:
            if a[-1] == 0.0:
                raise ParameterError(
                    "parameter 'initial_input' must be 0: the transfer function has a pole at s = 0, "
                    "so a constant input has no equilibrium", "initial_input")
            self._x0 = np.linalg.solve(A, -B[:, 0] * u0)

    def input_ports(self):
        return (Port("u", 1),)

    def output_ports(self):
        return (Port("y", 1),)

    def initial_cstate(self):
        return self._x0.copy()

    def outputs(self, ctx):
        y = ca.mtimes(ca.DM(self.D), ctx.u["u"])
        if self.n_cstate:
            y = y + ca.mtimes(ca.DM(self.C), ctx.x)
        return {"y": y}

    def derivatives(self, ctx):
        return ca.mtimes(ca.DM(self.A), ctx.x) + ca.mtimes(ca.DM(self.B), ctx.u["u"])
