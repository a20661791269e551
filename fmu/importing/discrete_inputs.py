"""Discrete inputs of a model-exchange FMU (FMI 2.0 Integer, Boolean, Enumeration and discrete
Real; FMI 3.0 the same and every Int/UInt), which the standard lets change only in event mode:
what the FMU holds in them, whether the inputs now differ, and the event that sets them. Methods
of ``FmuBlock`` (``self``), kept apart as ``fmu.importing.state`` keeps the snapshot."""

from __future__ import annotations

import numpy as np

__all__ = ["discrete_input_event", "discrete_inputs_changed", "discrete_starts"]


def discrete_starts(self) -> list[tuple | None]:
    """What the FMU holds in each discrete input after initialisation: its start value."""
    held: list[tuple | None] = []
    for (_, _, convert), port, discrete in zip(self._setters, self.fmu_interface.inputs, self._discrete):
        start = self._input_start(port) if discrete else None
        held.append(None if start is None else tuple(convert(v) for v in start))
    return held


def discrete_inputs_changed(self, u) -> bool:
    return any(discrete and self._held_discrete[i] != tuple(convert(v) for v in value.tolist())
               for i, (discrete, (_, _, convert), value) in enumerate(zip(self._discrete, self._setters, u)))


def discrete_input_event(self, t: float, x: np.ndarray, u) -> None:
    """A discrete input took a new value: the FMU's event at t (event mode, the discrete
    inputs set, its discrete update until it settles, continuous-time mode). The inputs come
    from upstream blocks, held over the step: the first evaluation that sees the new value is
    the one at the step's start. States the update resets are handed to the master at the end
    of the step (``on_step_completed``)."""
    fmu = self._instance
    fmu.enterEventMode()
    self._set_inputs(u)
    changed = self._event_iteration()
    fmu.enterContinuousTimeMode()
    self._indicators = self._event_indicators()
    if changed and x.size:
        self._reset_states = np.zeros(x.size)
        self._get_states(self._reset_states)
