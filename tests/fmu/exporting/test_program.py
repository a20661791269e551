"""The exporter's straight-line C: links kept as locals in evaluation order, and the Jacobian by
the chain rule over them (reverse accumulation inside each expression)."""

from __future__ import annotations

import numpy as np
import pytest
import sympy as sp

from blocks.symbolic import symbolic_jacobian
from cosim.errors import CosimError
from fmu.exporting.program import Links, c_assignments

x, y, m = sp.symbols("x y m", real=True)
a, b, c = sp.symbols("link.a link.b link.c", real=True)


def evaluate(entries, definitions, values):
    """The entries evaluated at the values, each definition once what it uses is known."""
    known, pending = dict(values), list(definitions)
    while pending:
        ready = [(s, e) for s, e in pending if e.free_symbols <= known.keys()]
        assert ready, "a definition uses a symbol nothing defines"
        known.update({s: float(e.xreplace(known)) for s, e in ready})
        pending = [d for d in pending if d[0] not in known]
    return np.array([float(sp.sympify(e).xreplace(known)) for e in entries])


def test_the_chain_rule_through_links_equals_the_derivative_of_the_composed_expression():
    # b uses a, c uses a and b; the rows use all three: nonsmooth parts included (|.|, sgn, max, piecewise)
    definitions = {
        c: sp.tanh(a * b) + sp.Abs(b) * sp.sign(x),
        a: x**2 * sp.sin(y) + sp.Max(x, 0.1 * y),
        b: sp.Piecewise((a * y, sp.Eq(m, 0)), (sp.exp(-a) - x, True)) + 3 * a,
    }
    links = Links(definitions, "test")
    assert [s for s, _ in links.definitions] == [a, b, c]  # evaluation order
    rows = [c * y + b, sp.sqrt(1 + a**2) * c, x * y]
    entries, used = links.jacobian(rows, [x, y])
    composed = [r.subs(c, definitions[c]).subs(b, definitions[b]).subs(a, definitions[a]) for r in rows]
    exact = symbolic_jacobian(sp.Matrix(composed), [x, y])
    for values in ({x: 0.7, y: -1.3, m: 0.0}, {x: -0.4, y: 2.1, m: 1.0}):
        expected = np.array([float(e.xreplace(values)) for e in exact])
        assert evaluate(entries, used, values) == pytest.approx(expected, rel=1e-12)
    assert links.closure(rows[0]) == frozenset({x, y, m})


def test_a_loop_among_the_links_is_an_algebraic_loop_naming_a_link():
    with pytest.raises(CosimError, match="algebraic loop through link"):
        Links({a: b + x, b: sp.sin(a)}, "the selection")


def test_the_c_code_defines_each_link_before_its_use():
    links = Links({b: sp.cos(a) * x, a: x + y}, "test")
    code = c_assignments(["out[0]", "out[1]"], [b * a, a], {x: sp.Symbol("X"), y: sp.Symbol("Y")},
                         definitions=links.definitions)
    lines = code.splitlines()
    first_a = next(i for i, line in enumerate(lines) if "= X + Y" in line)
    uses_cos = next(i for i, line in enumerate(lines) if "cos(" in line)
    assert first_a < uses_cos and lines[-2].startswith("    out[0] =") and lines[-1].startswith("    out[1] =")
