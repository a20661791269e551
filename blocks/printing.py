"""How block equations print as Python: the printer and the functions beside the math module that
lambdified and generated code use (b**2 as b*b, as C compilers round it)."""

from __future__ import annotations

import functools
import math
from typing import TYPE_CHECKING

if TYPE_CHECKING:  # annotations only
    import sympy as sp

__all__ = ["MATH", "PythonPrinter", "python_printer_class", "square_as_product"]


def square_as_product(printer, expr: sp.Pow) -> str | None:
    """``b*b`` for ``b**2``: the one power C compilers rewrite as a product, printed as one in
    both the Python and the C code so that the two engines round alike; else None."""
    import sympy as sp  # lazy: sympy (0.4-0.8 s) only where equations are built or code generated
    if expr.exp == 2:
        base = printer.parenthesize(expr.base, sp.printing.precedence.PRECEDENCE["Mul"])
        return f"({base}*{base})"
    return None


@functools.cache
def python_printer_class() -> type:
    """The printer's class, built on first use (sympy is imported only where code is printed)."""
    from sympy.printing.pycode import PythonCodePrinter  # lazy: sympy (0.4-0.8 s) only where code is printed

    class PythonPrinter(PythonCodePrinter):
        """lambdify's printer and settings (math functions unqualified, ``sign`` from ``MATH``),
        b**2 printed as b*b."""

        def __init__(self, settings: dict | None = None) -> None:
            super().__init__({"fully_qualified_modules": False, "inline": True, "allow_unknown_functions": True,
                              "user_functions": {name: name for name in MATH}, **(settings or {})})

        def _print_Pow(self, expr, rational=False):  # noqa: N802 - sympy's printer protocol
            return square_as_product(self, expr) or super()._print_Pow(expr, rational=rational)

    return PythonPrinter


def PythonPrinter(settings: dict | None = None):  # noqa: N802 - it stands for the class it builds
    """lambdify's printer and settings (math functions unqualified, ``sign`` from ``MATH``),
    b**2 printed as b*b: an instance of ``python_printer_class()``."""
    return python_printer_class()(settings)


#: What lambdified and generated Python code calls besides the math module.
MATH = {"sign": lambda x: math.copysign(1.0, x) if x else 0.0}
