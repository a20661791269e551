"""max and min of symbolic expressions for block equations, built without sympy's search for
redundant arguments (see ``Maximum``)."""

from __future__ import annotations

import sympy as sp

__all__ = ["Maximum", "Minimum"]


class Maximum(sp.Max):
    """max(a, b, ...), printed and differentiated as sympy's ``Max``, without its search for
    arguments that another one bounds when any is symbolic: that search factors the difference
    of every pair, again each time an expression holding it is rebuilt (every substitution), and
    it was 50 of the 77 s of exporting the controller with projection (two sums over its weights)
    for no change in the code generated. Numbers still fold."""

    def __new__(cls, *args, **options):
        args = [sp.sympify(a) for a in args]
        if not all(a.is_number for a in args):
            options["evaluate"] = False
        return super().__new__(cls, *args, **options)


class Minimum(sp.Min):
    """min(a, b, ...), as ``Maximum`` is max."""

    def __new__(cls, *args, **options):
        args = [sp.sympify(a) for a in args]
        if not all(a.is_number for a in args):
            options["evaluate"] = False
        return super().__new__(cls, *args, **options)


# sympy's C printer looks functions up by class name: these print as Max and Min do
Maximum.__name__, Minimum.__name__ = "Max", "Min"
