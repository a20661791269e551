"""A lowered block's assignments as Python lines, printed as ``SymbolicBlock`` lambdifies them:
over local names (``S3``, ``x0``, ``xs0`` at the stages after the first) for the engine's one
inlined loop (``python``), or over lists (``S[3]``, ``x[0]``) for the functions the locator of
located events calls (``python_events``)."""

from __future__ import annotations

import math

from cosim.engines.codegen.lowering import LoweredBlock, NamedPythonPrinter, Ref, print_assignments

__all__ = ["PythonBlockLines"]


class PythonBlockLines:
    """``arrays``: the signals, states, modes, parameters and rates are lists (a stage's state is
    passed in as ``x``); else each is a local variable of the one generated function."""

    def __init__(self, arrays: bool) -> None:
        self.arrays = arrays

    def slot(self, kind: str) -> str:
        """The format of one element of ``kind`` (S, x, d, m, p, r, g)."""
        return f"{kind}[{{}}]" if self.arrays else f"{kind}{{}}"

    def spell(self, ref: Ref, stage: int) -> str:
        kind = ref[0]
        if kind == "t":
            return "t" if stage == 0 or self.arrays else "ti"
        if kind == "x" and not self.arrays:
            return f"{'x' if stage == 0 else 'xs'}{ref[1]}"
        if kind == "c":
            if not math.isfinite(ref[1]):
                raise ValueError(f"an unconnected input's default is {ref[1]}")
            return f"({ref[1]!r})"
        return self.slot(kind).format(ref[1])

    def assign(self, lb: LoweredBlock, what, stage: int, temporary: str, target: str, rest=None) -> list[str]:
        render = {symbol: self.spell(ref, stage) for symbol, ref in lb.refs.items()}
        return print_assignments(what, NamedPythonPrinter, render, temporary, "{} = {}", "{} = {}", target, rest)

    def outputs(self, lb: LoweredBlock, stage: int) -> list[str]:
        """Its outputs (and the rates a held block computes with them), then its guards."""
        rates = None if lb.rates_first is None else (lb.n_outputs, self.slot("r"), lb.rates_first)
        return (self.assign(lb, lb.outputs, stage, f"_b{lb.index}o{{}}", self.slot("S"), rates)
                + self.assign(lb, lb.guards, stage, f"_b{lb.index}g{{}}", self.slot("g")))

    def update(self, lb: LoweredBlock) -> list[str]:
        """A held block's update at a hit."""
        n, first, d, r = lb.n_states, lb.first_state, self.slot("d"), self.slot("r")
        if lb.rates_first is not None:  # forward Euler on the rates its outputs computed
            return [f"{d.format(first + k)} = {d.format(first + k)} + {lb.interval!r} * {r.format(lb.rates_first + k)}"
                    for k in range(n)]
        if lb.updates is not None:  # all elements from the old state, then assigned
            lines = self.assign(lb, lb.updates, 0, f"_b{lb.index}u{{}}", f"_b{lb.index}n{{}}")
            return lines + [f"{d.format(first + k)} = _b{lb.index}n{first + k}" for k in range(n)]
        lines = self.assign(lb, lb.derivatives, 0, f"_b{lb.index}u{{}}", f"_b{lb.index}r{{}}")
        return lines + [f"{d.format(first + k)} = {d.format(first + k)} + {lb.interval!r} * _b{lb.index}r{k}"
                        for k in range(n)]
