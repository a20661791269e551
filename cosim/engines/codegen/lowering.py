"""From a diagram to the code generators' input: each symbolic block's expressions, cse'd once,
over references into the signal layout every engine shares (``cosim.core.layout``) and into the
continuous state x and the discrete state d (laid out as the interpreted master lays them out).
Generated code (C in ``c``, Python in ``python``) prints the same cse'd expressions in the same
term order as ``SymbolicBlock`` lambdifies them, so all engines round alike.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from blocks.printing import python_printer_class, square_as_product
from blocks.symbolic import equations_of, feedthrough_derivatives, rates_with_outputs, structurally_zero
from cosim.core.diagram import BlockDiagram, Simulation
from cosim.core.layout import SignalLayout, signal_layout
from cosim.engines.step import LoopPlan, StepPlan, Timing, held_signals, plan_step

if TYPE_CHECKING:  # annotations only
    import sympy as sp

__all__ = ["BlockEvents", "CPrinter", "LoweredBlock", "NamedPythonPrinter", "always", "c_reference", "lower",
           "print_assignments", "print_branched"]

#: A reference the printers render: ("t",), ("x", j) continuous state, ("d", j) discrete state,
#: ("m", j) mode, ("p", k) parameter, ("S", i) signal, ("c", value) an unconnected input's default.
Ref = tuple


def always(timing: Timing) -> bool:
    """Whether generated code evaluates a block at every point without a hit condition: a
    continuous block's own evaluation. Not ``every == 1``: the code is cached by structure, and a
    held block's period may be one step in one run and four in the next (its every-value is a
    run-time argument)."""
    return timing.continuous and timing.after is None


@dataclass
class Assignments:
    """``targets[k] = reduced[k]`` after the temporaries ``common`` (sympy's cse, as lambdify)."""

    common: list[tuple[sp.Symbol, sp.Expr]]
    reduced: list[sp.Expr]
    first: int  # targets are first, first + 1, ... of S, the guards or the state derivatives

    @classmethod
    def of(cls, exprs: list, first: int) -> Assignments:
        import sympy as sp  # lazy: sympy (0.4-0.8 s) only where equations are built or code generated
        if not exprs:
            return cls([], [], first)
        common, reduced = sp.cse(exprs, list=False)
        return cls(list(common), list(reduced), first)


@dataclass
class BlockEvents:
    """A continuous block's located events: its indicators (into z[first_indicator:]), the
    updates of its modes (m[first_mode:], into a scratch vector from 0) and, where its states
    jump when they change, the resets of its states (into a scratch vector from 0)."""

    first_mode: int
    n_modes: int
    first_indicator: int
    indicators: Assignments
    modes: Assignments
    resets: Assignments | None


@dataclass
class LoweredBlock:
    """One symbolic block: when it runs, its symbols' references and its assignments.

    A held block (``timing.continuous`` false) with states updates them at its hits: to ``updates``
    (first = its first element of d), or, without them, by forward Euler over ``interval`` s on
    its rates, as ``Block.update`` does: ``derivatives`` (first = 0, a scratch vector), or, where
    ``rates_first`` is set, the rates its ``outputs`` computed into r[rates_first:] (one cse over
    outputs and rates, ``blocks.symbolic.rates_with_outputs``)."""

    index: int  # position in diagram order
    name: str
    type_name: str
    timing: Timing
    refs: dict[sp.Symbol, Ref]
    outputs: Assignments
    guards: Assignments
    derivatives: Assignments
    updates: Assignments | None
    n_states: int
    first_state: int  # in x (continuous) or d (held)
    interval: float  # s between two updates (held blocks)
    n_outputs: int = 0
    rates_first: int | None = None  # in r
    events: BlockEvents | None = None

    @property
    def has_update(self) -> bool:
        """Whether the block is held and changes its states at its hits."""
        return not self.timing.continuous and (self.updates is not None or self.rates_first is not None
                                               or bool(self.derivatives.reduced))


@dataclass
class ExternalBlock:
    """A block without a symbolic form (hybrid runs): where its outputs go in S, and what each
    of its input elements reads (("S", i) or ("c", default))."""

    name: str
    first_output: int
    n_outputs: int
    inputs: list[Ref]
    #: a continuous one (a model-exchange FMU): its states in x, its outputs at the stages too
    continuous: bool = False
    first_state: int = 0
    n_states: int = 0
    at_stages: bool = False
    index: int = 0  # in the plan's evaluation order
    #: its event indicators (z[first_indicator:]), located as the symbolic blocks' are
    first_indicator: int = 0
    n_indicators: int = 0


@dataclass
class LoopStepCode:
    """One evaluation of a loop's span: the block (its index in ``Lowered.blocks``), when it is due
    (None: always; else its position in the held list), the signal slots of its inputs from inside
    the loop and of its outputs, its dy/du by those inputs (``feedthrough_derivatives``) and, for a
    step that reads torn values, whether each entry by them is structurally zero in the modes
    that hold (``structurally_zero``: the loop is open there when all are 1), else None."""

    block: int
    held: int | None
    inputs: list[int]
    outputs: list[int]
    jacobian: Assignments
    opens: Assignments | None = None


@dataclass
class LoweredLoop:
    """A loop solved at t_k (``stage`` false) or at the stages: its number, the torn slots, its steps."""

    index: int
    stage: bool
    slots: list[int]
    steps: list[LoopStepCode]
    span: tuple[int, int]  # in plan.outputs (t_k) or plan.minor (the stages)
    text: str = ""  # the cycle, for messages
    tears: list[str] = field(default_factory=list)  # the torn signals, for run.json


@dataclass
class Lowered:
    blocks: list[LoweredBlock]
    signals: SignalLayout
    plan: StepPlan
    n_x: int = 0
    n_d: int = 0
    n_r: int = 0  # rates held blocks compute with their outputs
    n_m: int = 0  # modes of the blocks with located events
    n_z: int = 0  # their event indicators
    externals: list[ExternalBlock] = field(default_factory=list)
    parameters: list[list[str]] = field(default_factory=list)  # [block, parameter symbol] per p[k]
    #: per guard: [block, message, expression text, [[symbol, reference text], ...]]
    guards: list[list] = field(default_factory=list)
    loops: list[LoweredLoop] = field(default_factory=list)
    held_signals: list[int] = field(default_factory=list)  # watched for input jumps (step.held_signals)

    def held(self) -> list[str]:
        """The held blocks evaluated at hits (their every-value a run-time argument), in order."""
        return [lb.name for lb in self.blocks if not lb.timing.continuous and lb.timing.every]

    def event_blocks(self) -> list[LoweredBlock]:
        """The symbolic blocks with located events, in evaluation order."""
        return [lb for lb in self.blocks if lb.events is not None]

    def event_units(self) -> list[LoweredBlock | ExternalBlock]:
        """Every block whose events are located, in evaluation order (the order events are
        handled): the symbolic ones with modes, the external ones with event indicators (FMUs)."""
        units = self.event_blocks() + [block for block in self.externals if block.n_indicators]
        return sorted(units, key=lambda unit: unit.index)

    def manifest(self) -> dict:
        """What a cached artefact needs besides itself (JSON): sizes, parameter names, guards,
        the held blocks, the external blocks."""
        return {"n_x": self.n_x, "n_d": self.n_d, "n_r": self.n_r, "n_y": self.signals.size,
                "n_m": self.n_m, "n_z": self.n_z,
                "event_blocks": [{"name": lb.name, "index": lb.index, "first_mode": lb.events.first_mode,
                                  "n_modes": lb.events.n_modes, "first_state": lb.first_state,
                                  "n_states": lb.n_states} if isinstance(lb, LoweredBlock) else
                                 {"name": lb.name, "index": lb.index, "first_mode": self.n_m, "n_modes": 0,
                                  "first_state": lb.first_state, "n_states": lb.n_states, "external": True}
                                 for lb in self.event_units()],
                "parameters": self.parameters,
                "guards": self.guards, "held": self.held(), "externals": [block.name for block in self.externals],
                "held_signals": self.held_signals,
                "loops": [{"index": loop.index, "stage": loop.stage, "span": list(loop.span), "text": loop.text,
                           "tears": loop.tears, "block": self.blocks[loop.steps[-1].block].name, "slots": loop.slots,
                           "steps": [{"block": self.blocks[step.block].name, "inputs": step.inputs,
                                      "outputs": step.outputs, "held": step.held} for step in loop.steps]}
                          for loop in self.loops],
                "continuous_externals": [block.name for block in self.externals if block.continuous]}


def c_reference(ref: Ref) -> str:
    """The C spelling of a reference, kept in the cache's manifest to word guard messages."""
    return {"t": "t", "x": "x[{}]", "d": "d[{}]", "m": "m[{}]", "p": "p[{}]", "S": "S[{}]"}.get(
        ref[0], "({!r})").format(*ref[1:])


def lower(diagram: BlockDiagram, simulation: Simulation | None = None) -> Lowered:
    """Every symbolic block of ``diagram`` (the others are left to the master: hybrid runs)."""
    layout = signal_layout(diagram)
    plan = plan_step(diagram, simulation or diagram.simulation)
    out = Lowered([], layout, plan)
    updating = {t.name for t in plan.updates}
    for i, timing in enumerate(plan.blocks):
        name = timing.name
        block = diagram.blocks[name]
        n_states = block.initial_state().size
        first_state = out.n_x if timing.continuous else out.n_d
        if timing.continuous:
            out.n_x += n_states
        else:
            out.n_d += n_states
        eq = equations_of(block)
        defaults = {port.name: np.broadcast_to(np.asarray(0.0 if port.default is None else port.default, float),
                                               (port.size,)) for port in block.input_ports()}
        if eq is None:
            inputs = [("S", slot) if slot is not None else ("c", float(value)) for port in block.input_ports()
                      for slot, value in zip(layout.slots[(name, port.name)], defaults[port.name])]
            first = layout.signals[(name, block.output_ports()[0].name)][0] if block.output_ports() else 0
            n_z = int(getattr(block, "n_event_indicators", 0)) if timing.continuous and block.has_state_events() \
                else 0
            out.externals.append(ExternalBlock(name, first, sum(p.size for p in block.output_ports()), inputs,
                                               timing.continuous, first_state, n_states, timing.at_stages, i,
                                               out.n_z, n_z))
            out.n_z += n_z
            continue
        kind = "x" if timing.continuous else "d"
        refs: dict[sp.Symbol, Ref] = {eq.time: ("t",)}
        refs.update({s: (kind, first_state + k) for k, s in enumerate(eq.states)})
        refs.update({mode.symbol: ("m", out.n_m + k) for k, mode in enumerate(eq.modes)})
        for pname, symbol in eq.parameters.items():
            refs[symbol] = ("p", len(out.parameters))
            out.parameters.append([name, pname])
        for port in block.input_ports():
            for symbol, slot, value in zip(eq.inputs[port.name], layout.slots[(name, port.name)],
                                           defaults[port.name]):
                refs[symbol] = ("S", slot) if slot is not None else ("c", float(value))
        outputs = [e for port in eq.outputs.values() for e in port]
        first = layout.signals[(name, block.output_ports()[0].name)][0] if block.output_ports() else 0
        held_update = not timing.continuous and timing.every and eq.states and name in updating
        explicit = held_update and eq.updates is not None
        with_outputs = held_update and rates_with_outputs(block, eq)
        derivatives = [] if explicit or with_outputs or (not timing.continuous and not held_update) \
            else list(eq.derivatives)
        out.blocks.append(LoweredBlock(
            i, name, type(block).__name__, timing, refs,
            Assignments.of(outputs + (list(eq.derivatives) if with_outputs else []), first),
            Assignments.of([g for g, _ in eq.guards], len(out.guards)),
            Assignments.of(derivatives, first_state if timing.continuous else 0),
            Assignments.of(list(eq.updates), first_state) if explicit else None,
            n_states, first_state,
            block.sample_time.period if block.sample_time.kind == "discrete" else float(plan.h),
            len(outputs), out.n_r if with_outputs else None))
        out.n_r += n_states if with_outputs else 0
        if eq.modes and timing.continuous:
            out.blocks[-1].events = BlockEvents(
                out.n_m, len(eq.modes), out.n_z, Assignments.of(list(eq.indicators), out.n_z),
                Assignments.of([mode.update for mode in eq.modes], 0),
                Assignments.of(list(eq.resets), 0) if eq.resets is not None else None)
            out.n_m += len(eq.modes)
            out.n_z += len(eq.indicators)
        out.guards += [[name, message, str(expr), sorted([str(v), c_reference(refs[v])] for v in expr.free_symbols
                                                         if v in refs)] for expr, message in eq.guards]
    out.held_signals = held_signals(diagram, plan).tolist()
    out.loops = [_lower_loop(diagram, out, loop, plan.outputs, False) for loop in plan.loops]
    out.loops += [_lower_loop(diagram, out, loop, plan.minor, True) for loop in plan.stage_loops]
    return out


def _lower_loop(diagram: BlockDiagram, lowered: Lowered, loop: LoopPlan, sequence: tuple[Timing, ...],
                stage: bool) -> LoweredLoop:
    """A loop's span as step code, as the interpreted engine builds its ``LoopSolver``: the inputs
    from inside the loop are those the span's evaluations write, and the torn slots."""
    layout = lowered.signals
    index = {lb.name: k for k, lb in enumerate(lowered.blocks)}
    held = lowered.held()
    span = sequence[loop.span[0]:loop.span[1]]

    def outputs(name: str) -> list[int]:
        block = diagram.blocks[name]
        return [i for port in block.output_ports() for i in range(*_extent(layout.signals[(name, port.name)]))]

    torn = []
    for block, port, element in loop.tears:
        start, size = layout.signals[(block, port)]
        torn += [start + element] if element is not None else list(range(start, start + size))
    inside = {i for t in span for i in outputs(t.name)} | set(torn)
    steps = []
    for t in span:
        block = diagram.blocks[t.name]
        slots = [s for port in block.input_ports() for s in layout.slots[(t.name, port.name)]]
        columns = tuple(j for j, s in enumerate(slots) if s in inside)
        exprs = feedthrough_derivatives(equations_of(block), columns)
        reads = tuple(j for j, s in enumerate(slots) if s in set(torn))
        opens = None
        if reads:
            opens = Assignments.of([structurally_zero(e) for e in
                                    feedthrough_derivatives(equations_of(block), reads)], 0)
        steps.append(LoopStepCode(index[t.name], None if always(t) else held.index(t.after or t.name),
                                  [slots[j] for j in columns], outputs(t.name), Assignments.of(exprs, 0), opens))
    return LoweredLoop(loop.index, stage, torn, steps, loop.span, loop.text,
                       [f"{b}.{p}" + ("" if e is None else f"[{e}]") for b, p, e in loop.tears])


def _extent(where: tuple[int, int]) -> tuple[int, int]:
    start, size = where
    return start, start + size


def print_assignments(assignments: Assignments, printer_class: type, render: dict, temporary: str,
                      declare: str, assign: str, target: str, rest: tuple[int, str, int] | None = None) -> list[str]:
    """Lines of code: ``declare.format(name, expr)`` per temporary (named ``temporary.format(k)``),
    then ``assign.format(target.format(first + k), expr)`` per target; with ``rest = (n, other,
    other_first)`` the targets from the n-th on are ``other.format(other_first + k - n)``.
    ``render`` maps symbols to their spelling in this language; ``printer_class(render)`` prints."""
    local = dict(render)
    lines = []
    for k, (symbol, expr) in enumerate(assignments.common):
        lines.append(declare.format(temporary.format(k), printer_class(local).doprint(expr)))
        local[symbol] = temporary.format(k)
    printer = printer_class(local)

    def where(k: int) -> str:
        if rest is not None and k >= rest[0]:
            return rest[1].format(rest[2] + k - rest[0])
        return target.format(assignments.first + k)

    return lines + [assign.format(where(k), printer.doprint(expr)) for k, expr in enumerate(assignments.reduced)]


@functools.cache
def _c_printer_class() -> type:
    import sympy as sp  # lazy: sympy (0.4-0.8 s) only where code is generated
    from sympy.printing.c import C99CodePrinter  # lazy: as sympy, the line above

    class CPrinter(C99CodePrinter):
        """C99, the symbols spelled as ``names`` says, b**2 as b*b (as the Python printer)."""

        def __init__(self, names: dict) -> None:
            super().__init__()
            self.names = names

        def _print_Symbol(self, symbol):  # noqa: N802 - sympy's printer protocol
            return self.names[symbol] if symbol in self.names else super()._print_Symbol(symbol)

        def _print_Pow(self, expr):  # noqa: N802
            base, exponent = expr.args
            if exponent in (3, 4) and isinstance(base, sp.Symbol) and self.names.get(base, "").startswith("m["):
                # a mode (-1, 0, +1) to an integer power: exact as a product, as it is in pow(); pow costs more
                return "*".join([f"{self.names[base]}"] * int(exponent))
            return square_as_product(self, expr) or super()._print_Pow(expr)

    return CPrinter


def CPrinter(names: dict):  # noqa: N802 - it stands for the class it builds (sympy's, so built on first use)
    """C99, the symbols spelled as ``names`` says, b**2 as b*b (as the Python printer)."""
    return _c_printer_class()(names)


def print_branched(assignments: Assignments, printer_class: type, render: dict, temporary: str,
                   target: str) -> list[str]:
    """Like ``print_assignments`` in C, but a target that is a Piecewise becomes if / else, and the
    temporaries only one branch needs are computed inside it: a branch not taken costs nothing (an
    indicator that is a velocity while sliding, an expensive holding force while stuck). The
    temporaries and expressions are those of the one cse, so every value is computed by the same
    operations as where it is shared (and as in the Python that lambdify prints)."""
    import sympy as sp  # lazy: sympy (0.4-0.8 s) only where equations are built or code generated
    names = {symbol: temporary.format(k) for k, (symbol, _) in enumerate(assignments.common)}
    local = {**render, **names}
    printer = printer_class(local)
    definition = dict(assignments.common)
    order = {symbol: k for k, (symbol, _) in enumerate(assignments.common)}

    def needed(expr) -> set:
        """The temporaries ``expr`` uses, transitively."""
        found, todo = set(), [s for s in sp.sympify(expr).free_symbols if s in definition]
        while todo:
            symbol = todo.pop()
            if symbol not in found:
                found.add(symbol)
                todo += [s for s in definition[symbol].free_symbols if s in definition]
        return found

    def declare(symbols: set, indent: str) -> list[str]:
        return [f"{indent}const double {names[s]} = {printer.doprint(definition[s])};"
                for s in sorted(symbols, key=order.__getitem__)]

    top = set().union(*(needed(e) for e in assignments.reduced if not isinstance(e, sp.Piecewise)))
    lines = declare(top, "    ")

    def assign(expr, where: str, indent: str, have: set) -> None:
        if not isinstance(expr, sp.Piecewise):
            lines.extend(declare(needed(expr) - have, indent))
            lines.append(f"{indent}{where} = {printer.doprint(expr)};")
            return
        branches(list(expr.args), where, indent, have)

    def branches(args: list, where: str, indent: str, have: set) -> None:
        (branch, condition), rest = args[0], args[1:]
        if condition == sp.true:
            assign(branch, where, indent, have)
            return
        lines.extend(declare(needed(condition) - have, indent))
        have = have | needed(condition)
        lines.append(f"{indent}if ({printer.doprint(condition)}) {{")
        assign(branch, where, indent + "    ", have)
        if rest:
            lines.append(f"{indent}}} else {{")
            branches(rest, where, indent + "    ", have)
        lines.append(f"{indent}}}")

    for k, expr in enumerate(assignments.reduced):
        if isinstance(expr, sp.Piecewise):  # in a block of its own: its temporaries are its own
            lines.append("    {")
            assign(expr, target.format(assignments.first + k), "        ", top)
            lines.append("    }")
        else:
            assign(expr, target.format(assignments.first + k), "    ", top)
    return lines


@functools.cache
def _named_python_printer_class() -> type:
    class NamedPythonPrinter(python_printer_class()):
        """Python exactly as ``SymbolicBlock`` lambdifies (its printer and settings), the symbols
        spelled as ``names`` says."""

        def __init__(self, names: dict) -> None:
            super().__init__()
            self.names = names

        def _print_Symbol(self, symbol):  # noqa: N802
            return self.names[symbol] if symbol in self.names else super()._print_Symbol(symbol)

    return NamedPythonPrinter


def NamedPythonPrinter(names: dict):  # noqa: N802 - it stands for the class it builds (sympy's, built on first use)
    """Python exactly as ``SymbolicBlock`` lambdifies (its printer and settings), the symbols
    spelled as ``names`` says."""
    return _named_python_printer_class()(names)
