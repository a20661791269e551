"""The handles a compiled loop calls an FMI 2.0 instance through: its component, the addresses
of the entry points it calls in the loaded binary, the value references of its Real inputs and
outputs in port order. ``Fmi2Slave`` (co-simulation: fmi2SetReal/fmi2GetReal/fmi2DoStep and its
timing; ``FmuBlock.fmi2_slave()``) and ``Fmi2Model`` (model exchange: time, states, inputs,
outputs, derivatives, completed integrator steps and event mode; ``FmuBlock.fmi2_model()``); the
generated C declares the same structs (``Slave``, ``Model``)."""

from __future__ import annotations

import ctypes

__all__ = ["Fmi2Model", "Fmi2Slave"]


class Fmi2Slave(ctypes.Structure):
    """``every``: communication points between two steps; ``interval``: the step size in s."""

    _fields_ = [("component", ctypes.c_void_p), ("set_real", ctypes.c_void_p), ("get_real", ctypes.c_void_p),
                ("do_step", ctypes.c_void_p), ("in_vr", ctypes.POINTER(ctypes.c_uint)),
                ("out_vr", ctypes.POINTER(ctypes.c_uint)), ("every", ctypes.c_long), ("interval", ctypes.c_double)]


#: Fmi2Model's entry points, in its field order
MODEL_FUNCTIONS = ("fmi2SetTime", "fmi2SetContinuousStates", "fmi2SetReal", "fmi2GetReal", "fmi2GetDerivatives",
                   "fmi2CompletedIntegratorStep", "fmi2EnterEventMode", "fmi2NewDiscreteStates",
                   "fmi2EnterContinuousTimeMode", "fmi2GetContinuousStates", "fmi2GetEventIndicators")


class Fmi2Model(ctypes.Structure):
    """``next_event``: the FMU's next time event in s (inf: none), kept up to date by the loop."""

    _fields_ = [("component", ctypes.c_void_p), *((name, ctypes.c_void_p) for name in (
                    "set_time", "set_states", "set_real", "get_real", "get_derivatives", "completed",
                    "enter_event_mode", "new_discrete_states", "enter_continuous_time_mode", "get_states",
                    "get_event_indicators")),
                ("in_vr", ctypes.POINTER(ctypes.c_uint)), ("out_vr", ctypes.POINTER(ctypes.c_uint)),
                ("next_event", ctypes.c_double)]
