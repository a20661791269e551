"""The time derivatives of a symbolic block's outputs where its equations give them, for a master
that extrapolates co-simulation units' inputs over a step (``cosim.engines.input_rates``)."""

from __future__ import annotations

import numpy as np

from blocks.printing import MATH, PythonPrinter

__all__ = ["output_rates"]


def output_rates(block, t: float, x: np.ndarray, u: tuple[np.ndarray, ...]) -> list[np.ndarray | None]:
    """``SymbolicBlock.output_rates``: per output port, its time derivative at (t, x, u) where the
    equations give it without the inputs' derivatives (dy/dt = dg/dt + dg/dx f, for outputs that
    read no input: a source, a state), else None."""
    import sympy as sp  # lazy: sympy (0.4-0.8 s) only where equations are built or code generated
    cache = block.__dict__.get("_output_rate_functions")
    if cache is None:
        eq = block.symbolic
        inputs = {v for port in eq.inputs.values() for v in port}
        cache = []
        for exprs in eq.outputs.values():
            exprs = [sp.sympify(e) for e in exprs]
            if any(e.free_symbols & inputs for e in exprs) or (eq.states and not eq.derivatives):
                cache.append(None)
                continue
            rates = [sp.diff(e, eq.time) + sum((sp.diff(e, s) * f for s, f in zip(eq.states, eq.derivatives)),
                                               sp.S.Zero) for e in exprs]
            cache.append(sp.lambdify(eq.arguments(), rates, modules=[MATH, "math"], printer=PythonPrinter()))
        block.__dict__["_output_rate_functions"] = cache
    args = block._args(t, x, u)
    return [None if f is None else np.array(f(*args), dtype=float) for f in cache]
