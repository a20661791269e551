"""Continuous linear dynamics: Integrator, TransferFunction, StateSpace."""

from __future__ import annotations

import numpy as np

from blocks.arithmetic import time_symbol
from blocks.base import Port, State
from blocks.parameters import Parameter, ParameterError
from blocks.symbolic import Equations, SymbolicBlock, element_symbols, port_symbols

__all__ = ["Integrator", "StateSpace", "TransferFunction"]


class Integrator(SymbolicBlock):
    """Integrator.

    dx/dt = u,  y = x,  x(0) = x0   (a scalar x0 applies to every element)
    """

    parameters = (Parameter("x0", 0.0, "vector", description="initial value"),)
    sample_times = frozenset({"continuous", "discrete"})

    def _size(self) -> int | None:
        return self.params.x0.size if self.params.x0.size > 1 else self.width

    def input_ports(self) -> tuple[Port, ...]:
        return (Port("u", self._size()),)

    def declared_feedthrough(self) -> dict[str, tuple[str, ...]]:
        return self.none_on_any()

    def output_ports(self) -> tuple[Port, ...]:
        return (Port("y", self._size()),)

    def states(self) -> tuple[State, ...]:
        n = self._size() or 1
        return (State("x", n, tuple(np.broadcast_to(self.params.x0, (n,)))),)

    def equations(self) -> Equations:
        import sympy as sp  # lazy: sympy (0.4-0.8 s) only where equations are built or code generated
        u = port_symbols(self.input_ports())["u"]
        x = list(sp.symbols(f"x_0:{len(u)}", real=True))
        return Equations(time=time_symbol(), states=x, inputs={"u": u}, parameters={}, outputs={"y": x},
                         derivatives=list(u))


class StateSpace(SymbolicBlock):
    """Linear state-space model.

    dx/dt = A x + B u,  y = C x + D u,  x(0) = x0
    (run with a period T: x[k+1] = x[k] + T (A x[k] + B u[k]), forward Euler)
    """

    sample_times = frozenset({"continuous", "discrete"})

    parameters = (
        Parameter("A", description="state matrix (n x n)", kind="matrix"),
        Parameter("B", description="input matrix (n x m)", kind="matrix"),
        Parameter("C", description="output matrix (p x n)", kind="matrix"),
        Parameter("D", 0.0, "matrix", description="feedthrough matrix (p x m); a scalar fills it"),
        Parameter("x0", 0.0, "vector", description="initial state (n); a scalar fills it"),
    )

    def setup(self) -> None:
        p = self.params
        A, B, C = p.A, p.B, p.C
        n = A.shape[0]
        if A.shape != (n, n):
            raise ParameterError("A", f"must be square, got shape {A.shape}")
        if B.shape[0] != n:
            raise ParameterError("B", f"must have {n} rows like A, got shape {B.shape}")
        if C.shape[1] != n:
            raise ParameterError("C", f"must have {n} columns like A, got shape {C.shape}")
        m, q = B.shape[1], C.shape[0]
        if p.D.size != 1 and p.D.shape != (q, m):
            raise ParameterError("D", f"must be {q} x {m} (or a scalar), got shape {p.D.shape}")
        if p.x0.size not in (1, n):
            raise ParameterError("x0", f"must have {n} elements (or be a scalar), got {p.x0.size}")
        D = np.broadcast_to(p.D, (q, m))
        self._set_matrices(A, B, C, D, np.broadcast_to(p.x0, (n,)))

    def _set_matrices(self, A, B, C, D, x0) -> None:
        self.A, self.B, self.C, self.D = (np.array(m, dtype=float) for m in (A, B, C, D))
        self.x0 = x0
        self._direct = bool(np.any(self.D != 0))  # structural: a zero D is left out (no feedthrough)

    def derived_parameters(self) -> dict[str, np.ndarray]:
        return {"A": self.A, "B": self.B, "C": self.C, "D": self.D}

    def input_ports(self) -> tuple[Port, ...]:
        return (Port("u", self.B.shape[1]),)

    def output_ports(self) -> tuple[Port, ...]:
        return (Port("y", self.C.shape[0]),)

    def states(self) -> tuple[State, ...]:
        return (State("x", self.A.shape[0], tuple(self.x0)),)

    def equations(self) -> Equations:
        import sympy as sp  # lazy: sympy (0.4-0.8 s) only where equations are built or code generated
        u = port_symbols(self.input_ports())["u"]
        x = list(sp.symbols(f"x_0:{self.A.shape[0]}", real=True))
        A, B, C, D = (element_symbols(name, m.shape) for name, m in zip("ABCD", (self.A, self.B, self.C, self.D)))

        def product(M, v):
            return [sum(M[i, j] * v[j] for j in range(len(v))) for i in range(M.shape[0])]

        y = product(C, x)
        if self._direct:
            y = [a + b for a, b in zip(y, product(D, u))]
        dx = [a + b for a, b in zip(product(A, x), product(B, u))]
        used = [*A.flat, *B.flat, *C.flat, *(D.flat if self._direct else ())]
        return Equations(time=time_symbol(), states=x, inputs={"u": u}, parameters={str(s): s for s in used},
                         outputs={"y": y}, derivatives=dx)


class TransferFunction(StateSpace):
    """Continuous, proper single-input single-output transfer function.

    Y(s)/U(s) = (num[0] s^k + ... + num[k]) / (den[0] s^n + ... + den[n]),  k <= n,
    realised in controllable canonical form with zero initial state
    (run with a period T: forward Euler on that realisation, as a digital controller would).
    """

    parameters = (
        Parameter("num", description="numerator coefficients, highest power first", kind="vector"),
        Parameter("den", description="denominator coefficients, highest power first", kind="vector"),
    )

    def setup(self) -> None:
        num = np.trim_zeros(np.asarray(self.params.num), "f")
        den = np.trim_zeros(np.asarray(self.params.den), "f")
        if den.size < 2:
            raise ParameterError("den", "needs degree >= 1 (use Gain for a static gain)")
        if num.size > den.size:
            raise ParameterError("num", "degree exceeds the denominator's: not proper")
        if num.size == 0:
            num = np.zeros(1)
        from scipy import signal  # lazy: scipy.signal takes 1 s to import; only a transfer function needs it

        A, B, C, D = signal.tf2ss(num, den)
        self._set_matrices(A, B, C, D, np.zeros(A.shape[0]))
