"""Sources that switch at given times (a ``Step``, which the master runs at communication
points) in an exported FMU: each relation of time in their outputs becomes a mode that flips only
at its time event, and the FMU states the next one (``model_time_events`` for the C runtime)."""

from __future__ import annotations

from typing import TYPE_CHECKING

from fmu.exporting.errors import ExportError
from fmu.exporting.program import Links, c_assignments

if TYPE_CHECKING:  # annotations only
    import sympy as sp

__all__ = ["TimeModes", "is_timed_source", "time_event_code"]


def is_timed_source(block) -> bool:
    """A symbolic block without states or inputs that the master runs at communication points
    (a ``Step``): exported with its switches at given times as time events."""
    return block.sample_time.kind == "fixed_in_minor_step" and not block.initial_state().size \
        and not block.input_ports()


class TimeModes:
    """The relations of time in a source's outputs (``time < t_step``) as modes: each changes only
    at the time event where its relation flips, as a Modelica relation does, so that no solver
    stage on either side of the switch sees the other value."""

    def __init__(self, block: str, time: sp.Symbol) -> None:
        self.block, self.time = block, time
        self.modes: list[tuple[str, sp.Symbol, sp.Expr]] = []  # (FMU name, symbol, relation)
        self.updates: list[sp.Expr] = []
        self.thresholds: list[sp.Expr] = []

    def held(self, expr: sp.Expr) -> sp.Expr:
        """``expr`` with each relation of time replaced by its mode; ExportError where time
        enters otherwise (a ramp, a sine: those are continuous blocks)."""
        import sympy as sp  # lazy: sympy (0.4-0.8 s) only where equations are built or code generated
        for relation in sorted(expr.atoms(sp.core.relational.Relational), key=sp.default_sort_key):
            if self.time in relation.free_symbols:
                expr = expr.xreplace({relation: sp.Gt(self._mode(relation), sp.Rational(1, 2))})
        if self.time in expr.free_symbols:
            raise ExportError(f"block '{self.block}': its output depends on time other than through switches at "
                              "given times; run it continuous to export it")
        return expr

    def _mode(self, relation: sp.Expr) -> sp.Symbol:
        import sympy as sp  # lazy: sympy (0.4-0.8 s) only where equations are built or code generated
        for _, symbol, known in self.modes:
            if known == relation:
                return symbol
        gap = sp.expand(relation.lhs - relation.rhs)
        slope = sp.diff(gap, self.time)
        if slope not in (1, -1) or self.time in (gap - slope * self.time).free_symbols:
            raise ExportError(f"block '{self.block}': the switch {relation} is not at a given time")
        symbol = sp.Symbol(f"{self.block}.time_mode{len(self.modes) + 1}", real=True)
        self.modes.append((str(symbol), symbol, relation))
        self.updates.append(sp.Piecewise((sp.Float(1.0), relation), (sp.Float(0.0), True)))
        self.thresholds.append(-(gap - slope * self.time) / slope)  # the time where the relation flips
        return symbol

    def mode_list(self, values: dict[sp.Symbol, float]) -> list[tuple[str, sp.Symbol, float]]:
        """The modes with their values at t = 0 (the parameters' ``values``)."""
        at_start = {self.time: 0.0, **values}
        return [(name, symbol, 1.0 if bool(relation.xreplace(at_start)) else 0.0)
                for name, symbol, relation in self.modes]


def time_event_code(times: list[sp.Expr], links: Links, names: dict[sp.Symbol, sp.Expr]) -> str:
    """model_time_events: the times at which the sources switch, from the parameters now (the
    runtime schedules the earliest after the present as the FMU's next time event)."""
    if not times:
        return ""
    return ("static void model_time_events(ModelInstance *M, double *te) {\n"
            + c_assignments([f"te[{k}]" for k in range(len(times))], times, names,
                            definitions=links.definitions) + "\n}\n")
