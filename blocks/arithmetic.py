"""Memoryless arithmetic: Gain, Sum, Product, Saturation."""

from __future__ import annotations

import numpy as np
import sympy as sp

from blocks.base import Block, Port
from blocks.parameters import Parameter, ParameterError
from blocks.symbolic import Equations, element_symbols

__all__ = ["Gain", "Product", "Saturation", "Sum"]

_ELEMENTWISE = frozenset({"continuous", "discrete"})


def _memoryless(block: Block, outputs: list[sp.Expr], inputs: dict[str, list[sp.Symbol]],
                parameters: dict[str, sp.Symbol]) -> Equations:
    return Equations(time=sp.Symbol("t", real=True), states=[], inputs=inputs, parameters=parameters,
                     outputs={"y": outputs})


def _input_symbols(block: Block) -> dict[str, list[sp.Symbol]]:
    return {p.name: list(sp.symbols(f"{p.name}_0:{p.size}", real=True)) for p in block.input_ports()}


class Gain(Block):
    """Gain.

    y = k u        (k scalar: elementwise, any width; k vector: elementwise, width len(k);
                    k matrix m x n: u has n elements, y has m)
    """

    parameters = (Parameter("k", 1.0, "array", description="gain: scalar, vector or matrix"),)
    sample_times = _ELEMENTWISE

    def setup(self) -> None:
        self._k = self.params.k

    def input_ports(self) -> tuple[Port, ...]:
        k = self._k
        return (Port("u", k.shape[1] if k.ndim == 2 else (k.size if k.ndim == 1 else self.width)),)

    def output_ports(self) -> tuple[Port, ...]:
        k = self._k
        return (Port("y", k.shape[0] if k.ndim == 2 else (k.size if k.ndim == 1 else self.width)),)

    def outputs(self, t, x, u):
        return (self._k @ u[0] if self._k.ndim == 2 else self._k * u[0],)

    def equations(self) -> Equations:
        inputs = _input_symbols(self)
        u = inputs["u"]
        if self._k.ndim == 0:
            k = sp.Symbol("k", real=True)
            return _memoryless(self, [k * v for v in u], inputs, {"k": k})
        k = element_symbols("k", self._k.shape)
        y = [k[i] * v for i, v in enumerate(u)] if k.ndim == 1 else \
            [sum(k[i, j] * u[j] for j in range(len(u))) for i in range(k.shape[0])]
        return _memoryless(self, y, inputs, {str(s): s for s in k.flat})

    def jacobians(self, t, x, u):
        n = u[0].size
        D = self._k if self._k.ndim == 2 else np.diag(np.broadcast_to(self._k, (n,)).astype(float))
        m = D.shape[0]
        return np.zeros((0, 0)), np.zeros((0, n)), np.zeros((m, 0)), D


class Sum(Block):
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
        self._signs = tuple(1.0 if s == "+" else -1.0 for s in signs)

    def input_ports(self) -> tuple[Port, ...]:
        return tuple(Port(f"u{i + 1}", self.width) for i in range(len(self._signs)))

    def output_ports(self) -> tuple[Port, ...]:
        return (Port("y", self.width),)

    def jacobians(self, t, x, u):
        n = u[0].size
        D = np.hstack([sign * np.eye(n) for sign in self._signs])
        return np.zeros((0, 0)), np.zeros((0, D.shape[1])), np.zeros((n, 0)), D

    def outputs(self, t, x, u):
        y = self._signs[0] * u[0]
        for sign, term in zip(self._signs[1:], u[1:]):
            y = y + sign * term
        return (y,)

    def equations(self) -> Equations:
        inputs = _input_symbols(self)
        columns = list(zip(*inputs.values()))
        y = [sum(sign * v for sign, v in zip(self._signs, column)) for column in columns]
        return _memoryless(self, y, inputs, {})


class Product(Block):
    """Elementwise product (and quotient) of the inputs u1, u2, ...

    y = u1 * u2 ...   (ops "*/" gives y = u1 / u2)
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

    def output_ports(self) -> tuple[Port, ...]:
        return (Port("y", self.width),)

    def outputs(self, t, x, u):
        y = np.ones_like(u[0])
        for op, term in zip(self.params.ops, u):
            y = y * term if op == "*" else y / term
        return (y,)

    def equations(self) -> Equations:
        inputs = _input_symbols(self)
        y = []
        for column in zip(*inputs.values()):
            value = sp.S.One
            for op, v in zip(self.params.ops, column):
                value = value * v if op == "*" else value / v
            y.append(value)
        return _memoryless(self, y, inputs, {})


class Saturation(Block):
    """Saturation.

    y = min(max(u, lower), upper)
    """

    parameters = (
        Parameter("lower", -1.0, description="lower limit"),
        Parameter("upper", 1.0, description="upper limit"),
    )
    sample_times = _ELEMENTWISE

    def setup(self) -> None:
        if self.params.lower > self.params.upper:
            raise ParameterError("lower", "must not exceed upper")

    def input_ports(self) -> tuple[Port, ...]:
        return (Port("u", self.width),)

    def output_ports(self) -> tuple[Port, ...]:
        return (Port("y", self.width),)

    def outputs(self, t, x, u):
        return (np.clip(u[0], self.params.lower, self.params.upper),)

    def equations(self) -> Equations:
        inputs = _input_symbols(self)
        lower, upper = sp.symbols("lower upper", real=True)
        return _memoryless(self, [sp.Min(sp.Max(v, lower), upper) for v in inputs["u"]], inputs,
                           {"lower": lower, "upper": upper})
