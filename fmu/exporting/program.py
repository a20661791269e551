"""Straight-line C from the blocks' expressions, with the connections inside an exported selection
kept as named intermediate values ("links"), never substituted into one another.

Substituting a block's outputs into the next block's equations makes expression trees that grow
with every connection and that sympy re-evaluates node by node (sgn, |.|, sqrt of a large argument
each ask for its sign): the paper's closed loop took minutes that way. Here every link is a C local
(``const double lk3 = ...;``) computed once, in evaluation order, from the locals before it, and
the Jacobian is the chain rule over the same links (forward mode, sparse by dependence): each
link's derivatives by the states and inputs it depends on are locals too, from the partial
derivatives of its own small expression. Exact, as the symbolic Jacobian of the composed
expressions was, and linear in the number of links.
"""

from __future__ import annotations

import functools
from collections.abc import Iterable, Sequence
from typing import TYPE_CHECKING

from cosim.errors import CosimError

if TYPE_CHECKING:  # annotations only
    import sympy as sp

__all__ = ["Links", "c_assignments", "c_names", "c_string", "model_check_c"]

Definition = tuple  # (sp.Symbol, sp.Expr)


def _in_order(definitions: Sequence[Definition], roots: Iterable[sp.Expr], what: str) -> list[Definition]:
    """The definitions the roots need (transitively), each after the ones it uses; a cycle among
    them is an algebraic loop (``what`` says where, for the error)."""
    import sympy as sp  # lazy: sympy (0.4-0.8 s) only where equations are built or code generated
    by_symbol = dict(definitions)
    rank = {s: k for k, (s, _) in enumerate(definitions)}
    done: set[sp.Symbol] = set()
    order: list[Definition] = []
    for root in roots:  # iterative depth-first walk: chains of links can be long
        pending = sorted(sp.sympify(root).free_symbols & by_symbol.keys() - done, key=rank.__getitem__)
        stack = [(s, False) for s in reversed(pending)]
        active: set[sp.Symbol] = set()
        while stack:
            symbol, expanded = stack.pop()
            if symbol in done:
                continue
            if expanded:
                active.discard(symbol)
                done.add(symbol)
                order.append((symbol, by_symbol[symbol]))
                continue
            if symbol in active:
                raise CosimError(f"{what}: an algebraic loop through {symbol}")
            active.add(symbol)
            stack.append((symbol, True))
            uses = sorted(by_symbol[symbol].free_symbols & by_symbol.keys() - done, key=rank.__getitem__)
            for used in reversed(uses):
                if used in active:
                    raise CosimError(f"{what}: an algebraic loop through {used}")
                stack.append((used, False))
    return order


@functools.cache
def _printer():
    """One printer: building one per statement costs more than printing."""
    from sympy.printing.c import C99CodePrinter  # lazy: sympy (0.4-0.8 s) only where code is generated

    return C99CodePrinter({"user_functions": {"_Weighted": "cr_weighted"}})


def c_assignments(targets: list[str], exprs: list[sp.Expr], names: dict[sp.Symbol, sp.Expr],
                  empty: str = "    (void)M;", definitions: Sequence[Definition] = (), share: bool = True) -> str:
    """C statements ``target = expr;`` with the symbols renamed by ``names`` (to C lvalues) and,
    first, the ``definitions`` (symbol, expression) the expressions use, as local constants in
    evaluation order; ``share``: common subexpressions shared as local constants too (not needed
    where the definitions are single operations already); ``empty`` stands in for no statement."""
    import sympy as sp  # lazy: sympy (0.4-0.8 s) only where equations are built or code generated
    exprs = [sp.sympify(e) for e in exprs]
    needed = _in_order(definitions, exprs, "C code")
    locals_ = {s: sp.Symbol(f"lk{k}") for k, (s, _) in enumerate(needed)}
    rename = {**names, **locals_}
    renamed = [sp.sympify(e).xreplace(rename) for e in [e for _, e in needed] + exprs]
    common, reduced = sp.cse(renamed, symbols=sp.numbered_symbols("tmp")) if share else ([], renamed)
    # the shared subexpressions and the locals, each after what it uses
    statements = list(common) + [(locals_[s], e) for (s, _), e in zip(needed, reduced)]
    ordered = _in_order(statements, [s for s, _ in statements], "C code")
    lines = [f"    const double {s} = {_printer().doprint(e)};" for s, e in ordered]
    lines += [f"    {target} = {_printer().doprint(e)};" for target, e in zip(targets, reduced[len(needed):])]
    return "\n".join(lines) if lines else empty


def _smooth_part(derivative: sp.Expr) -> sp.Expr:
    """sgn' = 0, as ``blocks.symbolic.symbolic_jacobian`` (dry friction linearised away from zero velocity)."""
    import sympy as sp  # lazy: sympy (0.4-0.8 s) only where equations are built or code generated
    return derivative.replace(sp.DiracDelta, lambda *args: sp.S.Zero)


def _product(weight: sp.Expr, partial: sp.Expr) -> sp.Expr:
    """weight * partial, and 0 where the weight is 0: the straight-line code evaluates every
    branch of a Piecewise, and an untaken one's derivative may be inf or NaN where it is (a stuck
    end point's 1/W_tt at W_tt = 0, a sliding one's mode); its weight, the branch's selector, is
    0 there and must stay 0, as 0 * inf would not."""
    if weight.is_Number or partial.is_Number:
        return weight * partial
    return _weighted_class()(weight, partial)


@functools.cache
def _weighted_class() -> type:
    import sympy as sp  # lazy: sympy (0.4-0.8 s) only where code is generated

    class _Weighted(sp.Function):
        """w * p that is 0 where w is 0 (``_product``; C: ``cr_weighted`` in c/runtime_common.c)."""

        @classmethod
        def eval(cls, weight, partial):  # numbers (a check, sympy's own evaluation): the product, 0 where w is
            if weight.is_Number and partial.is_Number:
                return sp.S.Zero if weight == 0 else weight * partial
            return None

    return _Weighted


class _Tape:
    """Expressions recorded as nodes of one operation each (equal subexpressions one node), and
    their gradients by reverse accumulation: differentiating a large expression in sympy walks its
    tree once per variable, this differentiates each small operation once."""

    def __init__(self) -> None:
        import sympy as sp  # lazy: sympy (0.4-0.8 s) only where equations are built or code generated
        self.nodes: list[Definition] = []
        self.adjoints: list[Definition] = []
        self._node_of: dict[sp.Expr, sp.Symbol] = {}
        self._position: dict[sp.Symbol, int] = {}
        self._partials: dict[sp.Symbol, list[tuple[sp.Symbol, sp.Expr]]] = {}  # node -> (argument, d node/d argument)
        self._names = sp.numbered_symbols("node", real=True)
        self._adjoint_names = sp.numbered_symbols("adjoint", real=True)

    def record(self, expr: sp.Expr) -> sp.Expr:
        """``expr`` as an atom or a node symbol (recording what it needs)."""
        import sympy as sp  # lazy: sympy (0.4-0.8 s) only where equations are built or code generated
        if expr.is_Atom:
            return expr
        if expr in self._node_of:
            return self._node_of[expr]
        if isinstance(expr, sp.Piecewise):  # conditions stay as they are: constant between events
            branches = [(self.record(e), c) for e, c in expr.args]
            operation = sp.Piecewise(*branches, evaluate=False)
            partials = [(e, sp.Piecewise(*[(int(j == k), c) for j, (_, c) in enumerate(branches)], evaluate=False))
                        for k, (e, _) in enumerate(branches) if isinstance(e, sp.Symbol)]
        else:
            arguments = [self.record(a) for a in expr.args]
            operation = expr.func(*arguments)
            partials = [(a, _smooth_part(sp.diff(operation, a))) for a in dict.fromkeys(arguments)
                        if isinstance(a, sp.Symbol)]
        node = next(self._names)
        self._node_of[expr] = node
        self._position[node] = len(self.nodes)
        self.nodes.append((node, operation))
        self._partials[node] = [(a, p) for a, p in partials if p != 0]
        return node

    def gradient(self, expr: sp.Expr, wrt: set[sp.Symbol]) -> dict[sp.Symbol, sp.Expr]:
        """d expr / d s for the symbols s of ``wrt`` it depends on (non-zero ones)."""
        import sympy as sp  # lazy: sympy (0.4-0.8 s) only where equations are built or code generated
        top = self.record(expr)
        if top not in self._position:
            return {top: sp.S.One} if top in wrt else {}
        adjoint: dict[sp.Symbol, sp.Expr] = {top: sp.S.One}
        found: dict[sp.Symbol, sp.Expr] = {}
        for node, _ in reversed(self.nodes[: self._position[top] + 1]):
            bar = adjoint.pop(node, None)
            if bar is None:
                continue
            if not bar.is_Atom:  # complete (every user of node came before): one local, not a growing tree
                named = next(self._adjoint_names)
                self.adjoints.append((named, bar))
                bar = named
            for argument, partial in self._partials[node]:
                into = adjoint if argument in self._position else found if argument in wrt else None
                if into is not None:
                    into[argument] = into.get(argument, sp.S.Zero) + _product(bar, partial)
        return found


class Links:
    """The links of a selection: ``definitions`` (placeholder, its source's output expression in
    terms of other placeholders), in evaluation order; ``closure`` gives the symbols an expression
    depends on through them."""

    def __init__(self, definitions: dict[sp.Symbol, sp.Expr], what: str) -> None:
        self.definitions = _in_order(list(definitions.items()), list(definitions), what)
        self._uses: dict[sp.Symbol, frozenset[sp.Symbol]] = {}
        for symbol, expr in self.definitions:
            self._uses[symbol] = self.closure(expr)

    def unknowns(self, symbols: list[sp.Symbol], values: list[sp.Expr]) -> None:
        """The torn values of the selection's loops (``fmu.exporting.loops``): each depends on
        what the ``values`` it must equal depend on (all its loops' together: a superset where
        there are several), and so does every link that reads one."""
        if not symbols:
            return
        uses: set[sp.Symbol] = set()
        for value in values:
            uses |= self.closure(value)
        for symbol in symbols:
            self._uses[symbol] = frozenset(uses - set(symbols))
        for symbol, expr in self.definitions:
            self._uses[symbol] = self.closure(expr)

    def closure(self, expr: sp.Expr) -> frozenset[sp.Symbol]:
        """The free symbols of ``expr`` with every link replaced by what it depends on."""
        import sympy as sp  # lazy: sympy (0.4-0.8 s) only where equations are built or code generated
        out: set[sp.Symbol] = set()
        for s in sp.sympify(expr).free_symbols:
            out |= self._uses[s] if s in self._uses else {s}
        return frozenset(out)

    def jacobian(self, rows: list[sp.Expr], knowns: list[sp.Symbol]) -> tuple[list[sp.Expr], list[Definition]]:
        """d rows / d knowns (row-major) through the links by the chain rule, sgn' = 0 as
        ``symbolic_jacobian``; and the definitions it uses: the links and, for each link, its
        derivative by each known it depends on (``d.<link>.<k>``)."""
        import sympy as sp  # lazy: sympy (0.4-0.8 s) only where equations are built or code generated
        column = {s: k for k, s in enumerate(knowns)}
        derivative: dict[sp.Symbol, dict[int, sp.Expr]] = {}  # link -> {known index: its symbol}
        extra: list[Definition] = []

        tape = _Tape()
        wrt = set(column) | {s for s, _ in self.definitions}

        def total(expr: sp.Expr) -> dict[int, sp.Expr]:
            terms: dict[int, list[sp.Expr]] = {}
            for s, partial in tape.gradient(expr, wrt).items():
                if s in column:
                    terms.setdefault(column[s], []).append(partial)
                else:
                    for k, d in derivative[s].items():
                        terms.setdefault(k, []).append(_product(partial, d))
            return {k: sp.Add(*t) for k, t in terms.items()}

        for symbol, expr in self.definitions:
            derivative[symbol] = {}
            for k, value in total(expr).items():
                d = sp.Symbol(f"d.{symbol}.{k}", real=True)
                extra.append((d, value))
                derivative[symbol][k] = d
        entries: list[sp.Expr] = []
        for row in rows:
            by_column = total(sp.sympify(row))
            entries += [by_column.get(k, sp.S.Zero) for k in range(len(knowns))]
        links = [(s, tape.record(e)) for s, e in self.definitions]
        return entries, tape.nodes + links + tape.adjoints + extra


def c_names(symbol_to_slot: dict[sp.Symbol, int]) -> dict[sp.Symbol, sp.Symbol]:
    """Each symbol's C lvalue: the instance's Real of that value reference."""
    import sympy as sp  # lazy: sympy (0.4-0.8 s) only where equations are built or code generated
    return {s: sp.Symbol(f"M->v.r[{slot}]") for s, slot in symbol_to_slot.items()}


def c_string(text: str) -> str:
    """A C string literal of ``text`` (printable ASCII kept, everything else escaped)."""
    return '"' + "".join(ch if 32 <= ord(ch) < 127 and ch not in '"\\?' else f"\\{ord(ch) & 0xFF:03o}"
                         for ch in text.encode("ascii", "replace").decode()) + '"'


def _guard_checks(guards: list[tuple[sp.Expr, str]], names: dict[sp.Symbol, sp.Expr], links: Links) -> str:
    """C for model_check: each guard (Equations.guards, e.g. the controller's singularity check)
    evaluated from the current values; the first that is not >= 0 is logged with its block, its
    message and its value, and fails the call (fmi2Error), as the engines stop there."""
    if not guards:
        return "    (void)M;"
    body = c_assignments([f"g[{k}]" for k in range(len(guards))], [g for g, _ in guards], names,
                         definitions=links.definitions)
    log = 'log_message(M, fmi2Error, "logStatusError", "%s: %s = %g < 0 at t = %g"'
    checks = "\n".join(
        f"    if (!(g[{k}] >= 0.0)) {{\n        {log}, {c_string(message)}, {c_string(str(expr))}, g[{k}], "
        f"M->v.time);\n        return fmi2Error;\n    }}"
        for k, (expr, message) in enumerate(guards))
    return f"    double g[{len(guards)}];\n{body}\n{checks}"


def model_check_c(guards: list[tuple[sp.Expr, str]], names: dict[sp.Symbol, sp.Expr], links: Links) -> str:
    """C of model_check, which the runtime calls after each step: a failed loop, the guards
    (``_guard_checks``), then every Real finite; fmi2OK or fmi2Error after logging why."""
    return f"""static fmi2Status model_check(ModelInstance *M) {{
    int k;
    if (M->v.loopFailed) return fmi2Error;
{_guard_checks(guards, names, links)}
    for (k = 0; k < N_REALS; k++) {{
        if (!isfinite(M->v.r[k])) {{
            log_message(M, fmi2Error, "logStatusError", "variable %d is not finite at t = %g", k, M->v.time);
            return fmi2Error;
        }}
    }}
    return fmi2OK;
}}"""
