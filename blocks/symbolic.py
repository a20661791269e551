"""Blocks whose equations are written once, symbolically (sympy), and from which the numeric
code the master calls, the C code of an exported FMU and exact Jacobians are all derived.

A subclass implements ``equations()`` returning ``Equations``: sympy symbols for time, the
states, each input port's elements and each numeric parameter, and expressions for each output
port's elements and for the state derivatives. Structural choices (``choice`` parameters) are
resolved in Python while building the expressions; numeric parameters stay symbols, so an
exported FMU keeps them tunable.
"""

from __future__ import annotations

import copy
import functools
from dataclasses import dataclass, field
from functools import cached_property
from typing import TYPE_CHECKING

import numpy as np

from blocks.base import Block, ModelError
from blocks.output_rates import output_rates
from blocks.printing import MATH, PythonPrinter, square_as_product

if TYPE_CHECKING:  # annotations only
    import sympy as sp

__all__ = ["MATH", "Equations", "EquationsError", "Mode", "PythonPrinter", "SymbolicBlock", "check_equations",
           "derived_feedthrough", "element_symbols", "equations_of", "feedthrough_derivatives", "guard_message",
           "port_symbols", "rates_with_outputs", "structurally_zero",
           "parameter_value", "smooth_sign", "square_as_product", "symbolic_jacobian"]


def smooth_sign(x: sp.Expr, width: sp.Expr) -> sp.Expr:
    """sgn(x) (sgn(0) = 0) for width <= 0, tanh(x / width) for width > 0.

    Symbols should be declared real (so that abs(x)' = sgn(x), not re/im terms).
    The division is guarded because generated code computes common subexpressions before it
    chooses a branch."""
    import sympy as sp  # lazy: sympy (0.4-0.8 s) only where equations are built or code generated
    return sp.Piecewise((sp.tanh(x / sp.Max(width, sp.Float(1e-300))), width > 0), (sp.sign(x), True))


def symbolic_jacobian(exprs: sp.Matrix, wrt: list[sp.Symbol]) -> sp.Matrix:
    """d exprs / d wrt, with sgn' = 0 (as a linearisation of dry friction away from zero
    velocity has it): DiracDelta and unevaluated derivatives of sign become 0."""
    import sympy as sp  # lazy: sympy (0.4-0.8 s) only where equations are built or code generated
    if not wrt or exprs.rows == 0:
        return sp.zeros(exprs.rows, len(wrt))
    jacobian = exprs.jacobian(wrt).replace(sp.DiracDelta, lambda *args: sp.S.Zero)
    return jacobian.replace(lambda e: isinstance(e, sp.Derivative) and e.expr.func == sp.sign, lambda e: sp.S.Zero)


def structurally_zero(expr: sp.Expr) -> sp.Expr:
    """1 where ``expr`` is 0 by its form in the modes and conditions that hold (a Piecewise branch
    that is the literal 0: a friction block's dependence on an input it reads only when stuck),
    else 0. Not a number that happens to be 0 (u2 in d(u1 u2)/du1 at u2 = 0)."""
    import sympy as sp  # lazy: sympy (0.4-0.8 s) only where equations are built or code generated
    expr = sp.sympify(expr)
    if expr == 0:
        return sp.Integer(1)
    if isinstance(expr, sp.Piecewise):
        return sp.Piecewise(*[(structurally_zero(e), c) for e, c in expr.args])
    return sp.Integer(0)


def feedthrough_derivatives(eq: Equations, columns: tuple[int, ...]) -> list[sp.Expr]:
    """d outputs / d inputs of ``eq`` (outputs stacked, by the inputs stacked, only the
    ``columns`` of them), row-major, in the printable form generated code needs: sgn' = 0 and
    the step Max and Min leave as a Piecewise (1 where the argument is the larger one)."""
    import sympy as sp  # lazy: sympy (0.4-0.8 s) only where equations are built or code generated
    inputs = tuple(s for port in eq.inputs.values() for s in port)
    outputs = tuple(sp.sympify(e) for port in eq.outputs.values() for e in port)
    return list(_feedthrough_derivatives(inputs, outputs, tuple(columns)))


@functools.lru_cache(maxsize=256)
def _feedthrough_derivatives(inputs: tuple, outputs: tuple, columns: tuple[int, ...]) -> tuple[sp.Expr, ...]:
    # kept by the expressions themselves: every diagram a process builds with the same block
    # equations (a test suite's or a sweep's variants) differentiates them once; sympy's answer
    # for the same expressions is the same, so the generated code is too
    import sympy as sp  # lazy: sympy (0.4-0.8 s) only where equations are built or code generated
    jacobian = symbolic_jacobian(sp.Matrix(list(outputs)), [inputs[c] for c in columns])
    return tuple(sp.sympify(e).replace(sp.Heaviside, lambda a, *h: sp.Piecewise((1, a > 0), (0, True)))
                 for e in jacobian)


@dataclass(frozen=True)
class Mode:
    """A discrete mode variable (a float such as -1, 0, +1): the equations use ``symbol`` where
    a switch would be (``sgn(dq)``, contact open or closed), so that between events every right-hand
    side is smooth. It starts at ``start`` and changes only at events, to ``update``: an
    expression of t, the states, the inputs, the parameters and the modes before the event."""

    symbol: sp.Symbol
    update: sp.Expr
    start: float = 0.0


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
    #: Conditions the equations need, as (expression, message): the run stops with ModelError
    #: (the message and the expression's value) where an expression is negative. Modelica's assert().
    guards: list[tuple[sp.Expr, str]] = field(default_factory=list)
    #: A held block's next state at a hit, x_d <- updates(t, x_d, u) (a unit delay: the input);
    #: None: forward Euler on ``derivatives`` over the block's interval (``Block.update``).
    updates: list[sp.Expr] | None = None
    #: Discrete modes (a continuous block's switches, located as events by the master).
    modes: list[Mode] = field(default_factory=list)
    #: Zero-crossing functions of t, x, u, p and the modes: an event where one changes sign.
    indicators: list[sp.Expr] = field(default_factory=list)
    #: The states just after the modes changed at an event, in t, x, u, p and the new modes
    #: (a joint that sticks: its velocity set to exactly 0); None: the states do not jump.
    resets: list[sp.Expr] | None = None

    def arguments(self) -> list[sp.Symbol]:
        """The argument order of the numeric functions: t, x, u (port by port), modes, p."""
        return [self.time, *self.states, *(s for port in self.inputs.values() for s in port),
                *(m.symbol for m in self.modes), *self.parameters.values()]


def element_symbols(name: str, shape: tuple[int, ...]) -> np.ndarray:
    """Real symbols ``name_i`` / ``name_i_j`` (0-based) for the elements of an array parameter
    (identifiers, so that generated Python and C code order terms alike)."""
    import sympy as sp  # lazy: sympy (0.4-0.8 s) only where equations are built or code generated
    out = np.empty(shape, dtype=object)
    for index in np.ndindex(*shape):
        out[index] = sp.Symbol("_".join([name, *map(str, index)]), real=True)
    return out


def port_symbols(ports) -> dict[str, list[sp.Symbol]]:
    """Real symbols ``u_0``, ``u_1``, ... for each port's elements."""
    import sympy as sp  # lazy: sympy (0.4-0.8 s) only where equations are built or code generated
    return {p.name: list(sp.symbols(f"{p.name}_0:{p.size}", real=True)) for p in ports}


def parameter_value(block: Block, name: str) -> float:
    """The value of the parameter symbol ``name`` of ``block.equations()``: a declared scalar
    (``Ke``), or an element (``segments_1_2``, see ``element_symbols``) of a declared array or
    of one of ``derived_parameters()``."""
    if name in block.params and np.ndim(block.params[name]) == 0:
        return float(block.params[name])
    arrays = {**{p: block.params[p] for p in block.params}, **block.derived_parameters()}
    parts = name.split("_")
    for k in range(1, len(parts)):  # the shortest array name that fits: "V_tau_3_5" is V_tau[3, 5]
        base, index = "_".join(parts[:k]), parts[k:]
        if base in arrays and all(i.isdigit() for i in index):
            array = np.asarray(arrays[base], dtype=float)
            position = tuple(int(i) for i in index)
            return float((array.reshape(-1) if len(position) == 1 else array)[position])
    raise KeyError(f"block '{block.name}' has no parameter '{name}'")


def guard_message(message: str, expression: str, value: float, symbols: list[tuple[str, float]]) -> str:
    """How a failed guard is worded by every engine: its message, expression and value, and the
    values of the expression's symbols (sorted by name)."""
    where = ", ".join(f"{name} = {v:.6g}" for name, v in symbols)
    return f"{message}: {expression} = {value:.4g} < 0 at {where}"


class EquationsError(ValueError):
    """A block's ``equations()`` that do not fit its declared ports or states."""


def equations_of(block: Block) -> Equations | None:
    """``block.equations()``, built once per block (and again if its inherited width changes),
    checked against the block's ports and states; None for a block without a symbolic form."""
    cached = block.__dict__.get("_symbolic_form")
    if cached is None or cached[0] != block.width:
        if block.width is None and block.inherits_width:
            raise EquationsError(f"block '{block.name}' ({type(block).__name__}) takes its port sizes from its "
                                 "connections: wire it in a diagram (or set its width) first")
        eq = block.equations()
        if eq is not None:
            check_equations(block, eq)
        cached = block.__dict__["_symbolic_form"] = (block.width, eq)
    return cached[1]


def check_equations(block: Block, eq: Equations) -> None:
    """Every port and state of ``block`` has its symbols/expressions in ``eq``, of its size;
    derivatives for continuous states, and every symbol used is declared in ``eq``."""
    import sympy as sp  # lazy: sympy (0.4-0.8 s) only where equations are built or code generated
    who = f"block '{block.name}' ({type(block).__name__})"
    for what, ports, given in (("input", block.input_ports(), eq.inputs), ("output", block.output_ports(), eq.outputs)):
        names = [p.name for p in ports]
        for name in set(given) - set(names):
            raise EquationsError(f"{who}: its equations have {what} '{name}', which is not one of its {what} "
                                 f"ports ({', '.join(names) or 'none'})")
        for port in ports:
            if port.name not in given:
                raise EquationsError(f"{who}: its equations give nothing for {what} port '{port.name}'")
            if len(given[port.name]) != port.size:
                raise EquationsError(f"{who}: {what} port '{port.name}' has size {port.size}, its equations "
                                     f"{len(given[port.name])} elements")
    n = block.initial_state().size
    if len(eq.states) != n:
        raise EquationsError(f"{who}: declares {n} states, its equations {len(eq.states)}")
    if eq.derivatives and len(eq.derivatives) != n:
        raise EquationsError(f"{who}: {n} states but {len(eq.derivatives)} derivatives")
    if eq.updates is not None and len(eq.updates) != n:
        raise EquationsError(f"{who}: {n} states but {len(eq.updates)} updates")
    if n and not eq.derivatives and eq.updates is None:
        raise EquationsError(f"{who}: its states have neither derivatives nor updates")
    if bool(eq.modes) != block.has_state_events() or bool(eq.modes) != bool(eq.indicators):
        raise EquationsError(f"{who}: {len(eq.modes)} modes and {len(eq.indicators)} event indicators, but "
                             f"has_state_events() is {block.has_state_events()} (modes need indicators, and a "
                             "continuous block that switches)")
    if eq.modes and type(block).mode_starts is not SymbolicBlock.mode_starts and \
            list(block.mode_starts()) != [m.start for m in eq.modes]:
        raise EquationsError(f"{who}: mode_starts() {list(block.mode_starts())} differ from its equations' "
                             f"{[m.start for m in eq.modes]}")
    if eq.resets is not None and len(eq.resets) != n:
        raise EquationsError(f"{who}: {n} states but {len(eq.resets)} resets")
    declared = block.declared_feedthrough() if isinstance(block, SymbolicBlock) else None
    if declared is not None and declared != derived_feedthrough(block, eq):
        raise EquationsError(f"{who}: declared_feedthrough() {declared} differs from its equations' "
                             f"{derived_feedthrough(block, eq)}")
    known = set(eq.arguments())
    for expr in (*(e for port in eq.outputs.values() for e in port), *eq.derivatives, *(eq.updates or ()),
                 *(g for g, _ in eq.guards), *eq.indicators, *(m.update for m in eq.modes), *(eq.resets or ())):
        unknown = sorted(str(v) for v in sp.sympify(expr).free_symbols - known)
        if unknown:
            raise EquationsError(f"{who}: its equations use {', '.join(unknown)}, which is not a declared time, "
                                 "state, input or parameter symbol")


def rates_with_outputs(block: Block, eq: Equations) -> bool:
    """Whether a held block (run sampled, stepping by forward Euler on its ``derivatives``)
    computes its rates together with its outputs, one cse over both, instead of evaluating its
    equations a second time at the update: where the rates read no input its outputs do not
    read (so every input they read is computed before the block's outputs are)."""
    import sympy as sp  # lazy: sympy (0.4-0.8 s) only where equations are built or code generated
    if block.sample_time.kind not in ("discrete", "fixed_in_minor_step") or not eq.states \
            or eq.updates is not None or not eq.derivatives:
        return False
    inputs = {v for port in eq.inputs.values() for v in port}

    def read(exprs) -> set:
        return set().union(*(sp.sympify(e).free_symbols for e in exprs)) & inputs

    return read(eq.derivatives) <= read([e for port in eq.outputs.values() for e in port])


def derived_feedthrough(block: Block, eq: Equations) -> dict[str, tuple[str, ...]]:
    """Output port -> the input ports whose symbols its expressions contain."""
    import sympy as sp  # lazy: sympy (0.4-0.8 s) only where equations are built or code generated
    out = {}
    for name, exprs in eq.outputs.items():
        used = set().union(*(sp.sympify(e).free_symbols for e in exprs)) if exprs else set()
        out[name] = tuple(port for port, symbols in eq.inputs.items() if used & set(symbols))
    return out


class SymbolicBlock(Block):
    """A block defined by ``equations()``: ``outputs``, ``derivatives``, ``update``,
    ``jacobians`` and ``feedthrough`` are all derived from it (the equations are checked
    against the declared ports and states when first built)."""

    def equations(self) -> Equations:
        raise NotImplementedError

    @property
    def symbolic(self) -> Equations:
        return equations_of(self)

    def declared_feedthrough(self) -> dict[str, tuple[str, ...]] | None:
        """The feedthrough said without building the equations, so that loading and checking a
        diagram and a cached compiled run need no sympy; None (the default): derived from them.
        Where a block says it, ``check_equations`` holds it to the derived one (the same dict)."""
        return None

    def feedthrough(self) -> dict[str, tuple[str, ...]]:
        """Declared, else derived from the expressions: an output reads the inputs it contains."""
        declared = self.declared_feedthrough()
        if declared is not None:
            return declared
        if self.width is None and self.inherits_width:  # not wired yet: elementwise, so width 1 tells
            probe = copy.copy(self)
            probe.__dict__ = {k: v for k, v in self.__dict__.items() if k not in _DERIVED}
            probe.width = 1
            return derived_feedthrough(probe, equations_of(probe))
        return derived_feedthrough(self, self.symbolic)

    @property
    def _numeric(self):
        cached = self.__dict__.get("_numeric_form")
        if cached is None or cached[0] is not self.symbolic:
            cached = self.__dict__["_numeric_form"] = (self.symbolic, self._compile_numeric(self.symbolic))
        return cached[1]

    def _compile_numeric(self, eq: Equations):
        import sympy as sp  # lazy: sympy (0.4-0.8 s) only where equations are built or code generated
        args = eq.arguments()
        flat_outputs = [e for port in eq.outputs.values() for e in port]

        def compile_(exprs):
            return sp.lambdify(args, exprs, modules=[MATH, "math"], cse=True, printer=PythonPrinter())

        # a held block's Euler rates in the outputs' function: one cse, as the generated engines do
        outputs = compile_(flat_outputs + (list(eq.derivatives) if rates_with_outputs(self, eq) else []))
        derivatives = compile_(eq.derivatives) if eq.derivatives else None
        splits = np.cumsum([len(port) for port in eq.outputs.values()])[:-1].tolist()
        guards = compile_([g for g, _ in eq.guards]) if eq.guards else None
        updates = compile_(eq.updates) if eq.updates else None
        events = None
        if eq.modes:
            events = (compile_(eq.indicators), compile_([m.update for m in eq.modes]),
                      compile_(eq.resets) if eq.resets is not None else None)
        return outputs, derivatives, splits, guards, updates, events

    @cached_property
    def _jacobian_functions(self):
        """Exact Jacobians of the symbolic equations (sgn' = 0 away from 0, as a linearisation
        of dry friction at a nonzero velocity has it)."""
        import sympy as sp  # lazy: sympy (0.4-0.8 s) only where equations are built or code generated
        eq = self.symbolic
        u = [s for port in eq.inputs.values() for s in port]
        y = sp.Matrix([e for port in eq.outputs.values() for e in port])
        f = sp.Matrix(eq.derivatives) if eq.derivatives else sp.zeros(0, 1)

        matrices = [symbolic_jacobian(f, eq.states), symbolic_jacobian(f, u),
                    symbolic_jacobian(y, eq.states), symbolic_jacobian(y, u)]
        modules = [{**MATH, "Heaviside": lambda v, h=0.5: 1.0 if v > 0 else (h if v == 0 else 0.0)}, "math"]
        return [(m.shape, sp.lambdify(eq.arguments(), list(m), modules=modules, cse=True)) for m in matrices]

    output_rates = output_rates  # dy/dt where the equations give it (blocks.output_rates)

    def feedthrough_jacobian(self, t, x, u, columns: tuple[int, ...] | None = None) -> list[float]:
        """dy/du at (t, x, u) (outputs stacked by the ``columns`` of the inputs stacked, all by
        default), row-major, exact (``feedthrough_derivatives``); an algebraic loop's Newton
        matrix is made of these (``cosim.engines.loops``)."""
        import sympy as sp  # lazy: sympy (0.4-0.8 s) only where equations are built or code generated
        if columns is None:
            columns = tuple(range(sum(len(p) for p in self.symbolic.inputs.values())))
        cache = self.__dict__.setdefault("_feedthrough_functions", {})
        function = cache.get(columns)
        if function is None:
            exprs = feedthrough_derivatives(self.symbolic, columns)
            function = cache[columns] = sp.lambdify(self.symbolic.arguments(), exprs, modules=[MATH, "math"],
                                                    cse=True, printer=PythonPrinter()) if exprs else None
        return [] if function is None else [float(v) for v in function(*self._args(t, x, u))]

    def feedthrough_open(self, t, x, u, columns: tuple[int, ...]) -> bool:
        """Whether no output depends on the ``columns`` of the inputs in the modes the block is in
        (every entry of dy/du there structurally zero): a loop torn at them is open here."""
        import sympy as sp  # lazy: sympy (0.4-0.8 s) only where equations are built or code generated
        cache = self.__dict__.setdefault("_feedthrough_functions", {})
        key = ("open", columns)
        function = cache.get(key)
        if function is None:
            exprs = [structurally_zero(e) for e in feedthrough_derivatives(self.symbolic, columns)]
            function = cache[key] = sp.lambdify(self.symbolic.arguments(), exprs, modules=[MATH, "math"],
                                                cse=True, printer=PythonPrinter()) if exprs else None
        return function is None or all(v == 1 for v in function(*self._args(t, x, u)))

    def jacobians(self, t, x, u):
        args = self._args(t, x, u)
        out = []
        for shape, function in self._jacobian_functions:
            out.append(np.array(function(*args), dtype=float).reshape(shape) if shape[0] * shape[1] else
                       np.zeros(shape))
        return tuple(out)

    def parameter_value(self, name: str) -> float:
        return parameter_value(self, name)

    def parameter_values(self) -> list[float]:
        """Numeric values of ``symbolic.parameters``, in their order."""
        return [self.parameter_value(name) for name in self.symbolic.parameters]

    def _guard_message(self, guard: tuple[sp.Expr, str], value: float, args: list[float]) -> str:
        expr, message = guard
        named = dict(zip(self.symbolic.arguments(), args))
        return guard_message(message, str(expr), value,
                             [(str(s), named[s]) for s in sorted(expr.free_symbols, key=str) if s in named])

    @cached_property
    def _parameter_values(self) -> list[float]:
        return self.parameter_values()

    def _args(self, t, x, u) -> list[float]:
        flat_u = [v for port in u for v in port.tolist()]
        return [t, *(x.tolist() if x is not None else ()), *flat_u, *self.modes.tolist(), *self._parameter_values]

    # -- located events ------------------------------------------------------------------------
    def switches_at_events(self) -> bool:
        """Whether ``equations()`` declares modes and event indicators (said without building
        them: planning a cached run needs no sympy). Blocks that switch override it."""
        return False

    def has_state_events(self) -> bool:
        """A continuous block that switches: the master locates its events."""
        return self.sample_time.kind == "continuous" and self.switches_at_events()

    @property
    def modes(self) -> np.ndarray:
        """The current values of the equations' modes (their starts until a run changes them)."""
        modes = self.__dict__.get("_modes")
        if modes is None:
            modes = self.__dict__["_modes"] = self.mode_starts()
        return modes

    def mode_starts(self) -> np.ndarray:
        """The modes' start values (``Mode.start``); blocks override it to say them without
        building their equations (a cached compiled run needs no sympy)."""
        return np.array([m.start for m in self.symbolic.modes], dtype=float) if self.has_state_events() \
            else np.zeros(0)

    def start(self, step: float) -> None:
        super().start(step)
        self.__dict__["_modes"] = self.mode_starts()
        self.modes_changed = False

    def event_indicators(self, t, x, u):
        events = self._numeric[5]
        return None if events is None else np.array(events[0](*self._args(t, x, u)), dtype=float)

    def on_event(self, t, x, u):
        """The modes' updates from the values before the event, then the states' resets with the
        new modes (a joint left at rest); the new state where the resets change it, else None.
        ``modes_changed`` says whether the modes changed (event iteration)."""
        events = self._numeric[5]
        self.modes_changed = False
        if events is None:
            return None
        new = np.array(events[1](*self._args(t, x, u)), dtype=float)
        if not np.array_equal(new, self.modes):
            self.modes_changed = True
            self.modes[:] = new
        if events[2] is None:
            return None
        reset = np.array(events[2](*self._args(t, x, u)), dtype=float)
        return None if np.array_equal(reset, x) else reset

    def settle_modes(self, t: float, x: np.ndarray, u: tuple[np.ndarray, ...]) -> np.ndarray:
        """The modes made consistent with (t, x, u) as the master settles them at an event
        (``on_event`` until they no longer change), for calling the equations directly; the
        state after any reset."""
        x = np.array(x, dtype=float)
        for _ in range(20):
            new = self.on_event(t, x, u)
            if new is not None:
                x = new
            if not self.modes_changed and new is None:
                return x
        raise ModelError(f"block '{self.name}': its modes do not settle at t = {t:g} s")

    def outputs(self, t, x, u):
        function, _, splits, guards, *_ = self._numeric
        args = self._args(t, x, u)
        if guards is not None:
            for value, guard in zip(guards(*args), self.symbolic.guards):
                if not value >= 0.0:
                    raise ModelError(self._guard_message(guard, value, args))
        values = function(*args)
        n = sum(len(port) for port in self.symbolic.outputs.values())
        if len(values) > n:  # the rates of the update at this very point (rates_with_outputs)
            self.__dict__["_rates"] = (args[:1 + len(x)], values[n:])
            values = values[:n]
        out, start = [], 0
        for stop in [*splits, len(values)]:
            out.append(values[start:stop])
            start = stop
        return out

    def derivatives(self, t, x, u):
        function = self._numeric[1]
        return np.array(function(*self._args(t, x, u)), dtype=float)

    def has_update(self) -> bool:
        return bool(self.initial_state().size)

    def update(self, t, x, u):
        """The equations' ``updates``, else forward Euler over the interval (``Block.update``)."""
        updates = self._numeric[4]
        if updates is not None:
            return np.array(updates(*self._args(t, x, u)), dtype=float)
        # the rates its outputs computed at this hit, from the inputs it sampled then (a sampled loop
        # evaluates the rest of the loop again after it: the inputs it reads now are the later ones)
        args, rates = self.__dict__.get("_rates", (None, None))
        if rates is not None and args == [t, *x.tolist()]:
            return x + self.update_interval * np.asarray(rates, dtype=float)
        return super().update(t, x, u)


#: per-instance caches of what is derived from the equations (a probe copy must not share them)
_DERIVED = ("_symbolic_form", "_numeric_form", "_jacobian_functions", "_parameter_values", "_rates", "_modes",
            "_output_rate_functions", "_feedthrough_functions")
