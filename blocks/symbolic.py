"""Blocks whose equations are written once, symbolically (sympy), and from which the numeric
code the master calls, the C code of an exported FMU and exact Jacobians are all derived.

A subclass implements ``equations()`` returning ``Equations``: sympy symbols for time, the
states, each input port's elements and each numeric parameter, and expressions for each output
port's elements and for the state derivatives. Structural choices (``choice`` parameters) are
resolved in Python while building the expressions; numeric parameters stay symbols, so an
exported FMU keeps them tunable.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
import sympy as sp

from blocks.base import Block

__all__ = ["Equations", "SymbolicBlock", "smooth_sign", "symbolic_jacobian"]


def smooth_sign(x: sp.Expr, width: sp.Expr) -> sp.Expr:
    """sgn(x) (sgn(0) = 0) for width <= 0, tanh(x / width) for width > 0.

    Symbols should be declared real (so that |x|' = sgn(x), not re/im terms).
    The division is guarded because generated code computes common subexpressions before it
    chooses a branch."""
    return sp.Piecewise((sp.tanh(x / sp.Max(width, sp.Float(1e-300))), width > 0), (sp.sign(x), True))


def symbolic_jacobian(exprs: sp.Matrix, wrt: list[sp.Symbol]) -> sp.Matrix:
    """d exprs / d wrt, with sgn' = 0 (as a linearisation of dry friction away from zero
    velocity has it): DiracDelta and unevaluated derivatives of sign become 0."""
    if not wrt or exprs.rows == 0:
        return sp.zeros(exprs.rows, len(wrt))
    jacobian = exprs.jacobian(wrt).replace(sp.DiracDelta, lambda *args: sp.S.Zero)
    return jacobian.replace(lambda e: isinstance(e, sp.Derivative) and e.expr.func == sp.sign, lambda e: sp.S.Zero)


@dataclass
class Equations:
    """A block's equations: ``outputs`` and ``derivatives`` are expressions in ``time``,
    ``states``, the ``inputs`` symbols and the ``parameters`` symbols."""

    time: sp.Symbol
    states: list[sp.Symbol]
    inputs: dict[str, list[sp.Symbol]]
    parameters: dict[str, sp.Symbol]
    outputs: dict[str, list[sp.Expr]]
    derivatives: list[sp.Expr] = field(default_factory=list)

    def arguments(self) -> list[sp.Symbol]:
        """The argument order of the numeric functions: t, x, u (port by port), p."""
        return [self.time, *self.states, *(s for port in self.inputs.values() for s in port),
                *self.parameters.values()]


_MATH = {"sign": lambda x: math.copysign(1.0, x) if x else 0.0}


class SymbolicBlock(Block):
    """A continuous block defined by ``equations()``; ``outputs``/``derivatives`` are derived."""

    def equations(self) -> Equations:
        raise NotImplementedError

    @cached_property
    def symbolic(self) -> Equations:
        return self.equations()

    @cached_property
    def _numeric(self):
        eq = self.symbolic
        args = eq.arguments()
        flat_outputs = [e for port in eq.outputs.values() for e in port]
        outputs = sp.lambdify(args, flat_outputs, modules=[_MATH, "math"], cse=True)
        derivatives = sp.lambdify(args, eq.derivatives, modules=[_MATH, "math"], cse=True) if eq.derivatives else None
        splits = np.cumsum([len(port) for port in eq.outputs.values()])[:-1].tolist()
        return outputs, derivatives, splits

    @cached_property
    def _jacobian_functions(self):
        """Exact Jacobians of the symbolic equations (sgn' = 0 away from 0, as a linearisation
        of dry friction at a nonzero velocity has it)."""
        eq = self.symbolic
        u = [s for port in eq.inputs.values() for s in port]
        y = sp.Matrix([e for port in eq.outputs.values() for e in port])
        f = sp.Matrix(eq.derivatives) if eq.derivatives else sp.zeros(0, 1)

        matrices = [symbolic_jacobian(f, eq.states), symbolic_jacobian(f, u),
                    symbolic_jacobian(y, eq.states), symbolic_jacobian(y, u)]
        modules = [{**_MATH, "Heaviside": lambda v, h=0.5: 1.0 if v > 0 else (h if v == 0 else 0.0)}, "math"]
        return [(m.shape, sp.lambdify(eq.arguments(), list(m), modules=modules, cse=True)) for m in matrices]

    def jacobians(self, t, x, u):
        args = self._args(t, x, u)
        out = []
        for shape, function in self._jacobian_functions:
            out.append(np.array(function(*args), dtype=float).reshape(shape) if shape[0] * shape[1] else
                       np.zeros(shape))
        return tuple(out)

    def parameter_values(self) -> list[float]:
        """Numeric values of ``symbolic.parameters``, in their order."""
        return [float(self.params[name]) for name in self.symbolic.parameters]

    @cached_property
    def _parameter_values(self) -> list[float]:
        return self.parameter_values()

    def _args(self, t, x, u) -> list[float]:
        flat_u = [v for port in u for v in port.tolist()]
        return [t, *(x.tolist() if x is not None else ()), *flat_u, *self._parameter_values]

    def outputs(self, t, x, u):
        function, _, splits = self._numeric
        values = function(*self._args(t, x, u))
        out, start = [], 0
        for stop in [*splits, len(values)]:
            out.append(values[start:stop])
            start = stop
        return out

    def derivatives(self, t, x, u):
        _, function, _ = self._numeric
        return np.array(function(*self._args(t, x, u)), dtype=float)
