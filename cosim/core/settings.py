"""The master's settings checked once, for the YAML ``simulation:`` section, ``--set`` and
``Diagram.simulate(...)`` alike: the same rules and the same words wherever they come from."""

from __future__ import annotations

import dataclasses
import math
from typing import Any

from cosim.core.diagram import Simulation, StepControl
from cosim.core.result import RESULT_FILES
from cosim.errors import CosimError

__all__ = ["INITIALIZATIONS", "LOOP_SOLVERS", "SOLVERS", "SettingError", "checked_simulation"]

SOLVERS = ("rk4", "heun", "euler")  # the default first; each a SOLVER_TABLEAUS entry
LOOP_SOLVERS = ("newton", "none")
INITIALIZATIONS = ("propagate", "start_values")  # the default first

_POSITIVE = ("t_end", "step", "event_tolerance", "loop_tolerance")  # seconds or relative, > 0 and finite
_WHOLE = ("record_every", "loop_max_iterations")  # counts >= 1


class SettingError(CosimError):
    """A master setting that cannot run: ``key`` is its name in ``simulation:``, ``hint`` a
    second line (the values it accepts)."""

    def __init__(self, key: str, message: str, hint: str = "") -> None:
        self.key, self.message, self.hint = key, message, hint
        super().__init__(f"{message}\n  {hint}" if hint else message)


def _number(value: Any) -> bool:
    return not isinstance(value, bool) and isinstance(value, (int, float))


def checked_simulation(sim: Simulation) -> Simulation:
    """``sim`` with its numbers as float / int, or the first setting that is wrong as a
    ``SettingError``: t_end, step and the tolerances > 0 and finite, whole counts >= 1, known
    solvers, and t_end a whole number of steps (a fixed-step master ends on a step)."""
    values: dict[str, Any] = {}
    for key in _POSITIVE:
        value = getattr(sim, key)
        if not _number(value) or not value > 0 or not math.isfinite(value):
            unit = " in s" if key in ("t_end", "step", "event_tolerance") else ""
            raise SettingError(key, f"simulation.{key} must be a number > 0{unit}, got {value!r}")
        values[key] = float(value)
    for key in _WHOLE:
        value = getattr(sim, key)
        if not _number(value) or not math.isfinite(value) or value < 1 or int(value) != value:
            raise SettingError(key, f"simulation.{key} must be a whole number >= 1, got {value!r}")
        values[key] = int(value)
    if sim.solver not in SOLVERS:
        raise SettingError("solver", f"unknown solver {sim.solver!r}", f"expected one of {', '.join(SOLVERS)}")
    if sim.loop_solver not in LOOP_SOLVERS:
        raise SettingError("loop_solver", f"unknown loop solver {sim.loop_solver!r}",
                           f"expected one of {', '.join(LOOP_SOLVERS)}")
    if sim.initialization not in INITIALIZATIONS:
        raise SettingError("initialization", f"unknown initialization {sim.initialization!r}",
                           f"expected one of {', '.join(INITIALIZATIONS)}")
    if sim.input_extrapolation not in (0, 1, 2) or isinstance(sim.input_extrapolation, bool):
        raise SettingError("input_extrapolation", f"simulation.input_extrapolation must be 0, 1 or 2, got "
                           f"{sim.input_extrapolation!r}", "0: inputs held over a step; 1, 2: extrapolated "
                           "by a polynomial of that order")
    values["input_extrapolation"] = int(sim.input_extrapolation)
    if sim.results_format not in RESULT_FILES:
        raise SettingError("results", f"unknown results format {sim.results_format!r}",
                           f"expected one of {', '.join(RESULT_FILES)}")
    if not isinstance(sim.results_plots, bool):
        raise SettingError("results", f"simulation.results.plots must be true or false, got {sim.results_plots!r}")
    t_end, step = values["t_end"], values["step"]
    if sim.step_control is not None:
        values["step_control"] = _checked_step_control(sim.step_control, step)
    if step > t_end:
        raise SettingError("step", f"step {step:g} s exceeds t_end {t_end:g} s")
    steps = t_end / step
    if abs(steps - round(steps)) > 1e-9 * max(1.0, steps):
        raise SettingError("t_end", f"t_end {t_end:g} s is not a whole number of steps of {step:g} s",
                           f"the nearest are {math.floor(steps) * step:g} s and {math.ceil(steps) * step:g} s")
    return dataclasses.replace(sim, **values)


def _checked_step_control(control: StepControl, step: float) -> StepControl:
    """Its tolerance > 0 and its steps 0 < min_step <= max_step <= step (the output interval)."""
    tolerance = control.tolerance
    if not _number(tolerance) or not tolerance > 0 or not math.isfinite(tolerance):
        raise SettingError("step_control", f"simulation.step_control.tolerance must be a number > 0, got {tolerance!r}")
    largest = step if control.max_step is None else control.max_step
    smallest = min(step / 64, largest) if control.min_step is None else control.min_step
    for key, value in (("min_step", smallest), ("max_step", largest)):
        if not _number(value) or not value > 0 or not math.isfinite(value):
            raise SettingError("step_control", f"simulation.step_control.{key} must be a number > 0 in s, "
                               f"got {value!r}")
    if not smallest <= largest <= step:
        raise SettingError("step_control", f"simulation.step_control: min_step {smallest:g} s <= max_step {largest:g} "
                           f"s <= step {step:g} s (the output interval) is needed")
    return StepControl(float(tolerance), float(smallest), float(largest))
