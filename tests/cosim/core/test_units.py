"""Modelica unit strings: connected ports must agree in dimension and scale."""

import pytest

from cosim.core.units import UnitError, compatible, parse_unit


@pytest.mark.parametrize("a, b", [("N.m", "m.N"), ("m/s2", "m/(s.s)"), ("N/s", "N.s-1"), ("kg.m2", "kg.m2"),
                                  ("1", ""), ("Hz", "1/s"), ("mm", "mm"), (None, "N"), ("km/h", "km/h")])
def test_compatible(a, b):
    assert compatible(a, b)


@pytest.mark.parametrize("a, b", [("m", "mm"), ("rad/s", "1/s"), ("N", "N.m"), ("s", "Hz"), ("deg", "rad")])
def test_incompatible(a, b):
    assert not compatible(a, b)


def test_parse_scale_and_dimension():
    scale, dims = parse_unit("kN.mm")
    assert scale == pytest.approx(1.0) and dims[:3] == (1, 2, -2)
    with pytest.raises(UnitError):
        parse_unit("furlong")
