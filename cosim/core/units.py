"""Modelica/FMI unit strings (``N.m``, ``rad/s``, ``m/s2``, ``kg.m2``, ``1``) reduced to SI
base dimensions and a scale, so that connected ports can be checked for compatibility."""

from __future__ import annotations

import math
import re

__all__ = ["UnitError", "compatible", "parse_unit"]

# exponents of (kg, m, s, A, K, mol, cd, rad), as in FMI's BaseUnit, and the factor to SI
_BASE = ("kg", "m", "s", "A", "K", "mol", "cd", "rad")


def _dims(**exps: int) -> tuple[int, ...]:
    return tuple(exps.get(b, 0) for b in _BASE)


_UNITS: dict[str, tuple[float, tuple[int, ...]]] = {
    "1": (1.0, _dims()),
    "kg": (1.0, _dims(kg=1)),
    "g": (1e-3, _dims(kg=1)),
    "m": (1.0, _dims(m=1)),
    "s": (1.0, _dims(s=1)),
    "min": (60.0, _dims(s=1)),
    "h": (3600.0, _dims(s=1)),
    "A": (1.0, _dims(A=1)),
    "K": (1.0, _dims(K=1)),
    "degC": (1.0, _dims(K=1)),
    "mol": (1.0, _dims(mol=1)),
    "cd": (1.0, _dims(cd=1)),
    "rad": (1.0, _dims(rad=1)),
    "deg": (math.pi / 180.0, _dims(rad=1)),
    "rev": (2.0 * math.pi, _dims(rad=1)),
    "rpm": (2.0 * math.pi / 60.0, _dims(rad=1, s=-1)),
    "Hz": (1.0, _dims(s=-1)),
    "N": (1.0, _dims(kg=1, m=1, s=-2)),
    "J": (1.0, _dims(kg=1, m=2, s=-2)),
    "W": (1.0, _dims(kg=1, m=2, s=-3)),
    "Pa": (1.0, _dims(kg=1, m=-1, s=-2)),
    "bar": (1e5, _dims(kg=1, m=-1, s=-2)),
    "V": (1.0, _dims(kg=1, m=2, s=-3, A=-1)),
    "C": (1.0, _dims(s=1, A=1)),
    "Ohm": (1.0, _dims(kg=1, m=2, s=-3, A=-2)),
    "l": (1e-3, _dims(m=3)),
}
_PREFIXES = {
    "Y": 1e24, "Z": 1e21, "E": 1e18, "P": 1e15, "T": 1e12, "G": 1e9, "M": 1e6, "k": 1e3,
    "h": 1e2, "da": 1e1, "d": 1e-1, "c": 1e-2, "m": 1e-3, "u": 1e-6, "n": 1e-9, "p": 1e-12,
    "f": 1e-15, "a": 1e-18,
}
_FACTOR = re.compile(r"^([A-Za-z]+)([+-]?\d+)?$")


class UnitError(ValueError):
    """A unit string that is not valid Modelica unit syntax (or uses an unknown symbol)."""


def _operand(symbol: str) -> tuple[float, tuple[int, ...]]:
    if symbol in _UNITS:
        return _UNITS[symbol]
    for prefix in sorted(_PREFIXES, key=len, reverse=True):
        if symbol.startswith(prefix) and symbol[len(prefix):] in _UNITS and symbol[len(prefix):] != "1":
            scale, dims = _UNITS[symbol[len(prefix):]]
            return _PREFIXES[prefix] * scale, dims
    raise UnitError(f"unknown unit symbol '{symbol}'")


def _product(text: str) -> tuple[float, tuple[int, ...]]:
    scale, dims = 1.0, _dims()
    for factor in text.split("."):
        if factor == "1":
            continue
        match = _FACTOR.match(factor)
        if not match:
            raise UnitError(f"cannot read unit factor '{factor}'")
        s, d = _operand(match.group(1))
        exponent = int(match.group(2) or 1)
        scale *= s**exponent
        dims = tuple(a + exponent * b for a, b in zip(dims, d))
    return scale, dims


def parse_unit(text: str) -> tuple[float, tuple[int, ...]]:
    """(scale to SI, exponents of kg, m, s, A, K, mol, cd, rad) of a Modelica unit string."""
    text = text.strip().replace("(", "").replace(")", "")
    if not text:
        return 1.0, _dims()
    numerator, *denominators = text.split("/")
    scale, dims = _product(numerator)
    for denominator in denominators:
        s, d = _product(denominator)
        scale /= s
        dims = tuple(a - b for a, b in zip(dims, d))
    return scale, dims


def compatible(a: str | None, b: str | None) -> bool:
    """True when a signal in unit ``a`` may feed a port in unit ``b`` without conversion.

    ``None`` (a port that takes any unit) is compatible with everything; unknown symbols are
    compared as written."""
    if a is None or b is None or a == b:
        return True
    try:
        (sa, da), (sb, db) = parse_unit(a), parse_unit(b)
    except UnitError:
        return False
    return da == db and math.isclose(sa, sb, rel_tol=1e-12)
