"""max and min of symbolic expressions for block equations, built without sympy's search for
redundant arguments (see ``Maximum``).

The classes subclass sympy's, so they are built on first use (``__getattr__``, PEP 562): a
diagram is loaded and checked without importing sympy. ``blocks.extrema.Maximum`` is the class
itself (pickle finds it there)."""

from __future__ import annotations

import functools

__all__ = ["Maximum", "Minimum"]  # noqa: F822 - built on first use (``__getattr__``)


@functools.cache
def _classes() -> dict[str, type]:
    import sympy as sp  # lazy: sympy (0.4-0.8 s) only where equations are built or code generated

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

    for cls in (Maximum, Minimum):
        cls.__module__, cls.__qualname__ = __name__, cls.__name__
    # sympy's C printer looks functions up by class name: these print as Max and Min do
    Maximum.__name__, Minimum.__name__ = "Max", "Min"
    return {"Maximum": Maximum, "Minimum": Minimum}


def __getattr__(name: str):
    if name in __all__:
        return _classes()[name]
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted([*globals(), *__all__])
