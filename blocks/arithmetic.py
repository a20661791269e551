"""Memoryless arithmetic: Gain, LinearTransformation, Sum, Product, Saturation."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from blocks.base import Port
from blocks.parameters import Parameter, ParameterError
from blocks.symbolic import Equations, Mode, SymbolicBlock, element_symbols, port_symbols

if TYPE_CHECKING:  # annotations only
    import sympy as sp

__all__ = ["Gain", "LinearTransformation", "Product", "Saturation", "Sum"]

_ELEMENTWISE = frozenset({"continuous", "discrete"})


def time_symbol():
    """The time symbol of the library's equations, t (real)."""
    import sympy as sp  # lazy: sympy (0.4-0.8 s) only where equations are built or code generated
    return sp.Symbol("t", real=True)


def memoryless(block: SymbolicBlock, outputs: dict[str, list[sp.Expr]],
               parameters: dict[str, sp.Symbol] | None = None) -> Equations:
    """Equations without states: ``outputs`` of the block's input-port symbols."""
    return Equations(time=time_symbol(), states=[], inputs=port_symbols(block.input_ports()),
                     parameters=parameters or {}, outputs=outputs)


class Gain(SymbolicBlock):
    """Gain.

    y = k u        (k scalar: elementwise, any width; k vector: elementwise, width len(k);
                    k matrix m x n: u has n elements, y has m)
    """

    parameters = (Parameter("k", 1.0, "array", description="gain: scalar, vector or matrix"),)
    sample_times = _ELEMENTWISE

    def input_ports(self) -> tuple[Port, ...]:
        k = self.params.k
        return (Port("u", k.shape[1] if k.ndim == 2 else (k.size if k.ndim == 1 else self.width)),)

    def declared_feedthrough(self) -> dict[str, tuple[str, ...]]:
        return self.all_on_all()

    def output_ports(self) -> tuple[Port, ...]:
        k = self.params.k
        return (Port("y", k.shape[0] if k.ndim == 2 else (k.size if k.ndim == 1 else self.width)),)

    def equations(self) -> Equations:
        import sympy as sp  # lazy: sympy (0.4-0.8 s) only where equations are built or code generated
        u = port_symbols(self.input_ports())["u"]
        if self.params.k.ndim == 0:
            k = sp.Symbol("k", real=True)
            return memoryless(self, {"y": [k * v for v in u]}, {"k": k})
        k = element_symbols("k", self.params.k.shape)
        y = [k[i] * v for i, v in enumerate(u)] if k.ndim == 1 else \
            [sum(k[i, j] * u[j] for j in range(len(u))) for i in range(k.shape[0])]
        return memoryless(self, {"y": y}, {str(s): s for s in k.flat})


class LinearTransformation(SymbolicBlock):
    """An affine map, as SSP's ``ssc:LinearTransformation`` on a connection (and a unit
    conversion such as degC -> K) transforms a signal.

    y = factor u + offset        (elementwise, any width)
    """

    parameters = (
        Parameter("factor", 1.0, "real", description="gain"),
        Parameter("offset", 0.0, "real", description="added after the gain [unit of y]"),
    )
    sample_times = _ELEMENTWISE

    def input_ports(self) -> tuple[Port, ...]:
        return (Port("u", self.width),)

    def declared_feedthrough(self) -> dict[str, tuple[str, ...]]:
        return self.all_on_all()

    def output_ports(self) -> tuple[Port, ...]:
        return (Port("y", self.width),)

    def equations(self) -> Equations:
        import sympy as sp  # lazy: sympy (0.4-0.8 s) only where equations are built or code generated
        factor, offset = sp.Symbol("factor", real=True), sp.Symbol("offset", real=True)
        u = port_symbols(self.input_ports())["u"]
        return memoryless(self, {"y": [factor * v + offset for v in u]}, {"factor": factor, "offset": offset})


class Sum(SymbolicBlock):
    """Sum of the inputs u1, u2, ... with signs.

    y = s1 u1 + s2 u2 + ...   (signs "+-" gives y = u1 - u2)
    """

    parameters = (
        Parameter("signs", "++", "string", description="one '+' or '-' per input, e.g. '+-'"),
    )
    sample_times = _ELEMENTWISE

    def setup(self) -> None:
        signs = self.params.signs
        if not signs or set(signs) - {"+", "-"}:
            raise ParameterError("signs", f"expected a string of '+' and '-', got {signs!r}")
        self._signs = tuple(1 if s == "+" else -1 for s in signs)

    def input_ports(self) -> tuple[Port, ...]:
        return tuple(Port(f"u{i + 1}", self.width) for i in range(len(self._signs)))

    def declared_feedthrough(self) -> dict[str, tuple[str, ...]]:
        return self.all_on_all()

    def output_ports(self) -> tuple[Port, ...]:
        return (Port("y", self.width),)

    def equations(self) -> Equations:
        columns = zip(*port_symbols(self.input_ports()).values())
        return memoryless(self, {"y": [sum(sign * v for sign, v in zip(self._signs, column)) for column in columns]})


class Product(SymbolicBlock):
    """Elementwise product (and quotient) of the inputs u1, u2, ...

    y = u1 * u2 ...   (ops ``"*/"`` gives y = u1 / u2)
    """

    parameters = (
        Parameter("ops", "**", "string", description="one '*' or '/' per input, e.g. '*/'"),
    )
    sample_times = _ELEMENTWISE

    def setup(self) -> None:
        ops = self.params.ops
        if not ops or set(ops) - {"*", "/"}:
            raise ParameterError("ops", f"expected a string of '*' and '/', got {ops!r}")

    def input_ports(self) -> tuple[Port, ...]:
        return tuple(Port(f"u{i + 1}", self.width) for i in range(len(self.params.ops)))

    def declared_feedthrough(self) -> dict[str, tuple[str, ...]]:
        return self.all_on_all()

    def output_ports(self) -> tuple[Port, ...]:
        return (Port("y", self.width),)

    def equations(self) -> Equations:
        import sympy as sp  # lazy: sympy (0.4-0.8 s) only where equations are built or code generated
        y = []
        for column in zip(*port_symbols(self.input_ports()).values()):
            value = sp.S.One
            for op, v in zip(self.params.ops, column):
                value = value * v if op == "*" else value / v
            y.append(value)
        return memoryless(self, {"y": y})


class Saturation(SymbolicBlock):
    """Saturation.

    y = min(max(u, lower), upper)

    Run continuous with ``zero_crossings`` (the default, as Simulink's), each element is in a
    mode (-1 at the lower limit, 0 between, +1 at the upper) that changes at located events
    (indicators u - lower and u - upper), so that between events y is smooth in u.
    """

    parameters = (
        Parameter("lower", -1.0, description="lower limit"),
        Parameter("upper", 1.0, description="upper limit"),
        Parameter("zero_crossings", True, "boolean", description="run continuous: the limits switch at located events"),
    )
    sample_times = _ELEMENTWISE

    def setup(self) -> None:
        if self.params.lower > self.params.upper:
            raise ParameterError("lower", "must not exceed upper")

    def switches_at_events(self) -> bool:
        return self.params.zero_crossings

    def mode_starts(self) -> np.ndarray:
        return np.zeros(self.width if self.has_state_events() else 0)

    def input_ports(self) -> tuple[Port, ...]:
        return (Port("u", self.width),)

    def declared_feedthrough(self) -> dict[str, tuple[str, ...]]:
        return self.all_on_all()

    def output_ports(self) -> tuple[Port, ...]:
        return (Port("y", self.width),)

    def equations(self) -> Equations:
        import sympy as sp  # lazy: sympy (0.4-0.8 s) only where equations are built or code generated
        lower, upper = sp.symbols("lower upper", real=True)
        u = port_symbols(self.input_ports())["u"]
        eq = memoryless(self, {"y": [sp.Min(sp.Max(v, lower), upper) for v in u]}, {"lower": lower, "upper": upper})
        if self.has_state_events():
            limits = sp.symbols(f"m_0:{len(u)}", real=True)
            eq.outputs["y"] = [sp.Piecewise((upper, sp.Eq(m, 1)), (lower, sp.Eq(m, -1)), (v, True))
                               for m, v in zip(limits, u)]
            eq.modes = [Mode(m, sp.Piecewise((1, v > upper), (-1, v < lower), (0, True))) for m, v in zip(limits, u)]
            eq.indicators = [z for v in u for z in (v - lower, v - upper)]
        return eq
