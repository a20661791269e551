"""From a diagram to the code generators' input: each symbolic block's expressions, cse'd once,
over references into the signal layout every engine shares (``cosim.layout``). Generated
code (C in ``cosim.compiled``, Python in ``cosim.generated``) prints the same cse'd expressions
in the same term order as ``SymbolicBlock`` lambdifies them, so all engines round alike.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import sympy as sp
from sympy.printing.c import C99CodePrinter

from blocks.symbolic import PythonPrinter, equations_of, square_as_product
from cosim.diagram import Diagram
from cosim.layout import SignalLayout, signal_layout

__all__ = ["CPrinter", "LoweredBlock", "NamedPythonPrinter", "c_reference", "lower", "print_assignments"]

#: A reference the printers render: ("t",), ("x", j) state, ("p", k) parameter, ("S", i) signal,
#: ("c", value) an unconnected input's default.
Ref = tuple


@dataclass
class Assignments:
    """``targets[k] = reduced[k]`` after the temporaries ``common`` (sympy's cse, as lambdify)."""

    common: list[tuple[sp.Symbol, sp.Expr]]
    reduced: list[sp.Expr]
    first: int  # targets are first, first + 1, ... of S, the guards or the state derivatives

    @classmethod
    def of(cls, exprs: list, first: int) -> Assignments:
        if not exprs:
            return cls([], [], first)
        common, reduced = sp.cse(exprs, list=False)
        return cls(list(common), list(reduced), first)


@dataclass
class LoweredBlock:
    """One symbolic block: its symbols' references and its assignments."""

    index: int  # position in diagram order
    name: str
    type_name: str
    refs: dict[sp.Symbol, Ref]
    outputs: Assignments
    guards: Assignments
    derivatives: Assignments
    n_states: int


@dataclass
class ExternalBlock:
    """A block without a symbolic form (hybrid runs): where its outputs go in S, and what each
    of its input elements reads (("S", i) or ("c", default))."""

    name: str
    first_output: int
    n_outputs: int
    inputs: list[Ref]


@dataclass
class Lowered:
    blocks: list[LoweredBlock]
    layout: SignalLayout
    n_x: int
    externals: list[ExternalBlock] = field(default_factory=list)
    parameters: list[list[str]] = field(default_factory=list)  # [block, parameter symbol] per p[k]
    #: per guard: [block, message, expression text, [[symbol, reference text], ...]]
    guards: list[list] = field(default_factory=list)


def c_reference(ref: Ref) -> str:
    """The C spelling of a reference, kept in the cache's layout file to word guard messages."""
    return {"t": "t", "x": "x[{}]", "p": "p[{}]", "S": "S[{}]"}.get(ref[0], "({!r})").format(*ref[1:])


def lower(diagram: Diagram) -> Lowered:
    """Every symbolic block of ``diagram`` (the others are left to the master: hybrid runs)."""
    layout = signal_layout(diagram)
    out = Lowered([], layout, 0)
    for i, name in enumerate(diagram.order):
        block = diagram.blocks[name]
        eq = equations_of(block)
        defaults = {port.name: np.broadcast_to(np.asarray(0.0 if port.default is None else port.default, float),
                                               (port.size,)) for port in block.input_ports()}
        if eq is None:
            inputs = [("S", slot) if slot is not None else ("c", float(value)) for port in block.input_ports()
                      for slot, value in zip(layout.slots[(name, port.name)], defaults[port.name])]
            first = layout.signals[(name, block.output_ports()[0].name)][0] if block.output_ports() else 0
            out.externals.append(ExternalBlock(name, first, sum(p.size for p in block.output_ports()), inputs))
            continue
        refs: dict[sp.Symbol, Ref] = {eq.time: ("t",)}
        refs.update({s: ("x", out.n_x + k) for k, s in enumerate(eq.states)})
        for pname, symbol in eq.parameters.items():
            refs[symbol] = ("p", len(out.parameters))
            out.parameters.append([name, pname])
        for port in block.input_ports():
            for symbol, slot, value in zip(eq.inputs[port.name], layout.slots[(name, port.name)],
                                           defaults[port.name]):
                refs[symbol] = ("S", slot) if slot is not None else ("c", float(value))
        outputs = [e for port in eq.outputs.values() for e in port]
        first = layout.signals[(name, block.output_ports()[0].name)][0] if block.output_ports() else 0
        out.blocks.append(LoweredBlock(
            i, name, type(block).__name__, refs, Assignments.of(outputs, first),
            Assignments.of([g for g, _ in eq.guards], len(out.guards)),
            Assignments.of(list(eq.derivatives), out.n_x), len(eq.states)))
        out.guards += [[name, message, str(expr), sorted([str(v), c_reference(refs[v])] for v in expr.free_symbols
                                                         if v in refs)] for expr, message in eq.guards]
        out.n_x += len(eq.states)
    return out


def print_assignments(assignments: Assignments, printer_class: type, render: dict, temporary: str,
                      declare: str, assign: str, target: str) -> list[str]:
    """Lines of code: ``declare.format(name, expr)`` per temporary (named ``temporary.format(k)``),
    then ``assign.format(target.format(first + k), expr)`` per target. ``render`` maps symbols to
    their spelling in this language; ``printer_class(render)`` prints."""
    local = dict(render)
    lines = []
    for k, (symbol, expr) in enumerate(assignments.common):
        lines.append(declare.format(temporary.format(k), printer_class(local).doprint(expr)))
        local[symbol] = temporary.format(k)
    printer = printer_class(local)
    return lines + [assign.format(target.format(assignments.first + k), printer.doprint(expr))
                    for k, expr in enumerate(assignments.reduced)]


class CPrinter(C99CodePrinter):
    """C99, the symbols spelled as ``names`` says, b**2 as b*b (as the Python printer)."""

    def __init__(self, names: dict) -> None:
        super().__init__()
        self.names = names

    def _print_Symbol(self, symbol):  # noqa: N802 - sympy's printer protocol
        return self.names[symbol] if symbol in self.names else super()._print_Symbol(symbol)

    def _print_Pow(self, expr):  # noqa: N802
        return square_as_product(self, expr) or super()._print_Pow(expr)


class NamedPythonPrinter(PythonPrinter):
    """Python exactly as ``SymbolicBlock`` lambdifies (its printer and settings), the symbols
    spelled as ``names`` says."""

    def __init__(self, names: dict) -> None:
        super().__init__()
        self.names = names

    def _print_Symbol(self, symbol):  # noqa: N802
        return self.names[symbol] if symbol in self.names else super()._print_Symbol(symbol)
