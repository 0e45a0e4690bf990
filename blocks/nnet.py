"""Three-layer perceptron with vector-valued nodes (seed Ch. 4.4, Eq. 4.18-4.47).

Pure CasADi arithmetic on one flat weight vector, so a block can keep the weights as its
discrete state and the same code runs on ``SX``/``MX`` symbols and on ``DM`` numbers. The
neural predictor (Ch. 4) and the neural controller (Ch. 7) both build on it.

Network (Fig. 4.1): N INPUT nodes X_i in R^{n_i}, N1 HIDDEN nodes X_1j in R^m, N2 OUTPUT
nodes X_2k in R^p.

* Eq. 4.18/4.19  X_1j = f(sum_i W_ij X_i + Theta_1j),   W_ij in R^{m x n_i}
* Eq. 4.20/4.21  X_2k = f(sum_j W_1jk X_1j + Theta_2k), W_1jk in R^{p x m}
* f is the componentwise sigmoid 1 / (1 + exp(-x)).

Stacking the nodes, the weights form block matrices W (N1 m x sum n_i) and W1 (N2 p x N1 m),
the thresholds vectors th1 (N1 m) and th2 (N2 p). ``coupling="diagonal"`` restricts every
block W_ij and W_1jk to a diagonal matrix (the uncoupled case remarked after Eq. 4.21; it
needs n_i = m = p).

Back propagation for the cost E = 1/2 sum_k E_k^T E_k with E_k = X_2k^d - X_2k (Eq. 4.22):

* Eq. 4.29  delta_1k = E_k^T diag(x_2k (1 - x_2k))
* Eq. 4.37  delta_j  = (sum_k delta_1k W_1jk) diag(x_1j (1 - x_1j))
* Eq. 4.31  Delta W_1jk   = eta1 delta_1k^T X_1j^T        (outer product, the tensor T_1 of 4.30)
* Eq. 4.39  Delta W_ij    = eta  delta_j^T X_i^T          (the tensor T of 4.38)
* Eq. 4.44  Delta Theta_2k = eta1_theta delta_1k^T
* Eq. 4.47  Delta Theta_1j = eta_theta  delta_j^T

With all four gains equal to eta, the increment is -eta times the gradient of Eq. 4.22 at the
given activations; :func:`Perceptron.increment` takes the activations as arguments so the
caller decides which ones to use (current or stored, see the predictor block).

Weight vector layout: [vec(W); th1; vec(W1); th2], ``vec`` column-major (CasADi's).
"""
from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np


def sigmoid(x):
    """Componentwise 1 / (1 + exp(-x)) (Fig. 4.2)."""
    return 1.0 / (1.0 + ca.exp(-x))


def scale(v, lo, hi):
    """Eq. 4.12: map v from (lo, hi) to (0, 1) componentwise; ``lo``/``hi`` numbers or arrays."""
    lo = ca.DM(np.asarray(lo, dtype=float))
    span = ca.DM(np.asarray(hi, dtype=float)) - lo
    return (v - lo) / span


def unscale(vs, lo, hi):
    """Eq. 4.13/4.14: map vs from (0, 1) back to (lo, hi) componentwise."""
    lo = ca.DM(np.asarray(lo, dtype=float))
    span = ca.DM(np.asarray(hi, dtype=float)) - lo
    return vs * span + lo


def _as_casadi(v):
    if isinstance(v, (np.ndarray, list, tuple, float, int)):
        return ca.DM(np.asarray(v, dtype=float))
    return v


@dataclass(frozen=True)
class Perceptron:
    """Sizes and layout of a vector-node three-layer perceptron; methods are the equations.

    ``in_sizes``: size n_i of each INPUT node; ``n_hidden``/``hidden_size``: N1 and m;
    ``n_out``/``out_size``: N2 and p; ``coupling``: ``"full"`` or ``"diagonal"``.
    Raises ``ValueError`` for inconsistent sizes.
    """

    in_sizes: tuple
    n_hidden: int
    hidden_size: int
    n_out: int
    out_size: int
    coupling: str = "full"

    def __post_init__(self):
        object.__setattr__(self, "in_sizes", tuple(int(s) for s in self.in_sizes))
        if not self.in_sizes or min(self.in_sizes) < 1:
            raise ValueError("the network needs at least one input node, each of size >= 1")
        if min(self.n_hidden, self.hidden_size, self.n_out, self.out_size) < 1:
            raise ValueError("node counts and node sizes must be >= 1")
        if self.coupling not in ("full", "diagonal"):
            raise ValueError(f"coupling must be 'full' or 'diagonal', got {self.coupling!r}")
        if self.coupling == "diagonal" and (
            set(self.in_sizes) != {self.hidden_size} or self.out_size != self.hidden_size
        ):
            raise ValueError(
                "diagonal coupling needs every input node, hidden node and output node "
                f"of the same size (got inputs {self.in_sizes}, hidden {self.hidden_size}, "
                f"outputs {self.out_size})"
            )

    # -- sizes ---------------------------------------------------------------------
    @property
    def n_in(self) -> int:
        return sum(self.in_sizes)

    @property
    def n_h(self) -> int:
        return self.n_hidden * self.hidden_size

    @property
    def n_o(self) -> int:
        return self.n_out * self.out_size

    @property
    def n_weights(self) -> int:
        return self.n_h * self.n_in + self.n_h + self.n_o * self.n_h + self.n_o

    def _offsets(self):
        a = self.n_h * self.n_in
        b = a + self.n_h
        c = b + self.n_o * self.n_h
        return a, b, c, c + self.n_o

    # -- layout --------------------------------------------------------------------
    def unpack(self, w):
        """Split the weight vector into (W, th1, W1, th2)."""
        w = _as_casadi(w)
        a, b, c, e = self._offsets()
        W = ca.reshape(w[0:a], self.n_h, self.n_in)
        th1 = w[a:b]
        W1 = ca.reshape(w[b:c], self.n_o, self.n_h)
        th2 = w[c:e]
        return W, th1, W1, th2

    def pack(self, W, th1, W1, th2):
        """Inverse of :meth:`unpack`."""
        return ca.vertcat(ca.vec(W), th1, ca.vec(W1), th2)

    def structure(self) -> np.ndarray:
        """0/1 vector over the weights: 1 where a weight exists under ``coupling``."""
        if self.coupling == "full":
            return np.ones(self.n_weights)
        m = self.hidden_size
        W = np.kron(np.ones((self.n_hidden, len(self.in_sizes))), np.eye(m))
        W1 = np.kron(np.ones((self.n_out, self.n_hidden)), np.eye(m))
        return np.concatenate([W.ravel(order="F"), np.ones(self.n_h), W1.ravel(order="F"), np.ones(self.n_o)])

    def initial_weights(self, rng: np.random.Generator, init_scale: float) -> np.ndarray:
        """Weights and thresholds drawn uniformly from (-init_scale, init_scale)."""
        return rng.uniform(-init_scale, init_scale, self.n_weights) * self.structure()

    # -- equations -----------------------------------------------------------------
    def forward(self, w, x):
        """Eq. 4.18-4.21: stacked input x (n_in) -> (hidden activations h (n_h), outputs o (n_o))."""
        W, th1, W1, th2 = self.unpack(w)
        h = sigmoid(ca.mtimes(W, _as_casadi(x)) + th1)
        o = sigmoid(ca.mtimes(W1, h) + th2)
        return h, o

    def cost(self, w, x, target):
        """Eq. 4.22: 1/2 sum_k (X_2k^d - X_2k)^T (X_2k^d - X_2k) at input x."""
        _, o = self.forward(w, x)
        err = _as_casadi(target) - o
        return 0.5 * ca.dot(err, err)

    def deltas(self, w, h, o, e):
        """Eq. 4.29 and 4.37: output deltas (n_o x B) and hidden deltas (n_h x B).

        ``e`` is the output error X^d - X (n_o x B); ``h``/``o`` the activations whose sigmoid
        slopes enter the deltas; each of the B columns is one activation set.
        """
        _, _, W1, _ = self.unpack(w)
        delta1 = _as_casadi(e) * o * (1 - o)
        delta = ca.mtimes(W1.T, delta1) * h * (1 - h)
        return delta1, delta

    def increment(self, w, x, h, o, e, eta, eta1, eta_theta, eta1_theta):
        """Eq. 4.31, 4.39, 4.44, 4.47: the weight-vector increment Delta w.

        ``x``, ``h``, ``o``: the input, hidden and output activations the update is based
        on; ``e``: output error (n_o). Each may hold B columns (n_in x B, n_h x B, n_o x B,
        n_o x B): the result is then the sum of the B increments, formed as dense products
        (sum_b delta_b x_b^T = Delta X^T) with the gains applied to the deltas first, which
        keeps the symbolic tick short. Gains: ``eta`` (INPUT->HIDDEN weights), ``eta1``
        (HIDDEN->OUTPUT weights), ``eta_theta`` (hidden thresholds), ``eta1_theta`` (output
        thresholds). Weights absent under diagonal coupling get no increment.
        """
        delta1, delta = self.deltas(w, h, o, e)
        dW = ca.mtimes(eta * delta, _as_casadi(x).T)
        dW1 = ca.mtimes(eta1 * delta1, _as_casadi(h).T)
        dth1 = eta_theta * ca.sum2(delta)
        dth2 = eta1_theta * ca.sum2(delta1)
        dw = self.pack(dW, dth1, dW1, dth2)
        if self.coupling != "full":
            dw = dw * ca.DM(self.structure())
        return dw
