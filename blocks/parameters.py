"""Parameter declarations: name, kind, default, unit, allowed range; checking and conversion."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

__all__ = ["REQUIRED", "Parameter", "ParameterError"]


class _Required:
    def __repr__(self) -> str:
        return "REQUIRED"


#: Default of a parameter that the diagram must give.
REQUIRED: Any = _Required()

_NUMERIC_KINDS = ("real", "integer", "vector", "matrix", "array")
KINDS = ("real", "integer", "boolean", "string", "choice", *_NUMERIC_KINDS[2:])


class ParameterError(ValueError):
    """A parameter value its declaration rejects. ``parameter`` names it."""

    def __init__(self, parameter: str, message: str) -> None:
        self.parameter = parameter
        self.reason = message
        super().__init__(f"parameter '{parameter}': {message}")


@dataclass(frozen=True)
class Parameter:
    """A block parameter.

    kinds: ``real`` (float), ``integer``, ``boolean``, ``string``, ``choice`` (one of
    ``choices``), ``vector`` (1-D floats; a scalar is a vector of one), ``matrix`` (2-D floats;
    a scalar is 1x1, a flat list one row), ``array`` (a scalar, vector or matrix of floats).
    ``minimum``/``maximum`` bound every element (inclusive unless ``exclusive_minimum``).
    ``structural``: whether a new value changes the block's equations, and so the compiled
    code (None: yes for integer, boolean, string and choice, no for numbers, whose values the
    generated code takes at run time, but an array's shape is). A seed that only draws values
    the equations take as parameters is ``structural=False``.
    """

    name: str
    default: Any = REQUIRED
    kind: str = "real"
    unit: str | None = None
    description: str = ""
    minimum: float | None = None
    maximum: float | None = None
    exclusive_minimum: bool = False
    choices: tuple[str, ...] = field(default=())
    structural: bool | None = None

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ValueError(f"parameter kind must be one of {KINDS}, got {self.kind!r}")

    @property
    def is_structural(self) -> bool:
        return self.kind in ("integer", "boolean", "string", "choice") if self.structural is None else self.structural

    @property
    def required(self) -> bool:
        return self.default is REQUIRED

    def default_value(self) -> Any:
        if self.required:
            raise ParameterError(self.name, "is required and has no default")
        return self.coerce(self.default)

    def range_text(self) -> str:
        if self.kind == "choice":
            return " | ".join(self.choices)
        lo = "" if self.minimum is None else f"{'>' if self.exclusive_minimum else '>='} {self.minimum:g}"
        hi = "" if self.maximum is None else f"<= {self.maximum:g}"
        return ", ".join(s for s in (lo, hi) if s)

    def coerce(self, value: Any) -> Any:
        """The checked value in its Python form; raises ParameterError naming the parameter."""
        kind = self.kind
        if kind == "boolean":
            if not isinstance(value, (bool, np.bool_)):
                raise ParameterError(self.name, f"expected true or false, got {value!r}")
            return bool(value)
        if kind == "string":
            if not isinstance(value, str):
                raise ParameterError(self.name, f"expected a string, got {value!r}")
            return value
        if kind == "choice":
            if value not in self.choices:
                raise ParameterError(
                    self.name, f"expected one of {', '.join(self.choices)}, got {value!r}"
                )
            return value
        if kind == "integer":
            number = self._scalar(value)
            if not float(number).is_integer():
                raise ParameterError(self.name, f"expected an integer, got {value!r}")
            self._check_range(np.array([number]))
            return int(number)
        if kind == "real":
            number = self._scalar(value)
            self._check_range(np.array([number]))
            return float(number)
        array = self._array(value)
        if kind == "vector":
            if array.ndim > 1:
                raise ParameterError(self.name, f"expected a vector, got shape {array.shape}")
            array = array.reshape(-1)
        elif kind == "matrix":
            if array.ndim > 2:
                raise ParameterError(self.name, f"expected a matrix, got shape {array.shape}")
            array = np.atleast_2d(array)
        elif array.ndim > 2:
            raise ParameterError(self.name, "expected a scalar, vector or matrix")
        self._check_range(array)
        array.setflags(write=False)
        return array

    def _scalar(self, value: Any) -> float:
        if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, float, np.number)):
            raise ParameterError(self.name, f"expected a number, got {value!r}")
        if math.isnan(float(value)):
            raise ParameterError(self.name, "is NaN")
        return value

    def _array(self, value: Any) -> np.ndarray:
        def check(v: Any) -> None:
            if isinstance(v, (list, tuple)):
                for item in v:
                    check(item)
            elif isinstance(v, (bool, np.bool_)) or not isinstance(v, (int, float, np.number)):
                raise ParameterError(self.name, f"expected numbers, got {v!r}")

        if isinstance(value, np.ndarray):
            array = np.array(value, dtype=float)
        else:
            check(value)
            try:
                array = np.array(value, dtype=float)
            except ValueError:
                raise ParameterError(self.name, "rows of different lengths") from None
        if array.size == 0:
            raise ParameterError(self.name, "is empty")
        if np.isnan(array).any():
            raise ParameterError(self.name, "contains NaN")
        return array

    def _check_range(self, array: np.ndarray) -> None:
        if self.minimum is not None:
            bad = array <= self.minimum if self.exclusive_minimum else array < self.minimum
            if bad.any():
                raise ParameterError(
                    self.name, f"value {array[bad][0]:g} out of range ({self.range_text()})"
                )
        if self.maximum is not None and (array > self.maximum).any():
            raise ParameterError(
                self.name, f"value {array[array > self.maximum][0]:g} out of range ({self.range_text()})"
            )

    def json_schema(self) -> dict[str, Any]:
        """JSON Schema of the value as written in a diagram (``${name}`` references allowed)."""
        number: dict[str, Any] = {"type": "number"}
        if self.minimum is not None:
            number["exclusiveMinimum" if self.exclusive_minimum else "minimum"] = self.minimum
        if self.maximum is not None:
            number["maximum"] = self.maximum
        ref = {"$ref": "#/$defs/reference"}
        if self.kind == "boolean":
            schema: dict[str, Any] = {"anyOf": [{"type": "boolean"}, ref]}
        elif self.kind == "string":
            schema = {"type": "string"}
        elif self.kind == "choice":
            schema = {"anyOf": [{"enum": list(self.choices)}, ref]}
        elif self.kind == "integer":
            schema = {"anyOf": [dict(number, type="integer"), ref]}
        elif self.kind == "real":
            schema = {"anyOf": [number, ref]}
        else:
            element = {"anyOf": [number, ref]}
            vector = {"type": "array", "items": element}
            matrix = {"type": "array", "items": {"anyOf": [vector, ref]}}
            schema = {"anyOf": [number, vector, matrix, ref]}
        schema["description"] = self.description + (f" [{self.unit}]" if self.unit else "")
        return schema
