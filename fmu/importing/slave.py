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
    """``every``: communication points between two steps; ``interval``: the step size in s;
    ``version`` 2 or 3."""

    _fields_ = [("component", ctypes.c_void_p), ("set_real", ctypes.c_void_p), ("get_real", ctypes.c_void_p),
                ("do_step", ctypes.c_void_p), ("in_vr", ctypes.POINTER(ctypes.c_uint)),
                ("out_vr", ctypes.POINTER(ctypes.c_uint)), ("every", ctypes.c_long), ("interval", ctypes.c_double),
                # FMI 3.0 (fmi3SetFloat64 / fmi3GetFloat64 / fmi3DoStep behind the same fields): its
                # value references count apart from its values (an array variable has one for many)
                ("version", ctypes.c_long), ("n_in_vr", ctypes.c_long), ("n_out_vr", ctypes.c_long),
                # a step-controlled run's macro steps (cosim.engines.compiled_steps): the FMU state got, set
                # and freed around a rejected step; the inputs' derivatives (FMI 2.0) from ``rates`` (the
                # first then the second derivatives, NULL: held)
                ("get_state", ctypes.c_void_p), ("free_state", ctypes.c_void_p), ("set_state", ctypes.c_void_p),
                ("set_derivatives", ctypes.c_void_p), ("rates", ctypes.POINTER(ctypes.c_double))]


#: Fmi2Slave's FMU state entry points (get, free, set) by FMI version
STATE_FUNCTIONS = {2: ("fmi2GetFMUstate", "fmi2FreeFMUstate", "fmi2SetFMUstate"),
                   3: ("fmi3GetFMUState", "fmi3FreeFMUState", "fmi3SetFMUState")}


#: Fmi2Model's entry points, in its field order
MODEL_FUNCTIONS = ("fmi2SetTime", "fmi2SetContinuousStates", "fmi2SetReal", "fmi2GetReal", "fmi2GetDerivatives",
                   "fmi2CompletedIntegratorStep", "fmi2EnterEventMode", "fmi2NewDiscreteStates",
                   "fmi2EnterContinuousTimeMode", "fmi2GetContinuousStates", "fmi2GetEventIndicators")


MODEL_FUNCTIONS_3 = ("fmi3SetTime", "fmi3SetContinuousStates", "fmi3SetFloat64", "fmi3GetFloat64",
                     "fmi3GetContinuousStateDerivatives", "fmi3CompletedIntegratorStep", "fmi3EnterEventMode",
                     "fmi3UpdateDiscreteStates", "fmi3EnterContinuousTimeMode", "fmi3GetContinuousStates",
                     "fmi3GetEventIndicators")


class Fmi2Model(ctypes.Structure):
    """``next_event``: the FMU's next time event in s (inf: none), kept up to date by the loop."""

    _fields_ = [("component", ctypes.c_void_p), *((name, ctypes.c_void_p) for name in (
                    "set_time", "set_states", "set_real", "get_real", "get_derivatives", "completed",
                    "enter_event_mode", "new_discrete_states", "enter_continuous_time_mode", "get_states",
                    "get_event_indicators")),
                ("in_vr", ctypes.POINTER(ctypes.c_uint)), ("out_vr", ctypes.POINTER(ctypes.c_uint)),
                ("next_event", ctypes.c_double),
                # FMI 3.0: the fmi3 entry points of the same names behind the fields (set/get Float64,
                # completed integrator step and update discrete states called as FMI 3.0 has them)
                ("version", ctypes.c_long), ("n_in_vr", ctypes.c_long), ("n_out_vr", ctypes.c_long)]


def _address(dll, name: str) -> int:
    return ctypes.cast(getattr(dll, name), ctypes.c_void_p).value


def _optional(dll, name: str) -> int | None:
    """An entry point the binary may lack (the FMU state and input derivative calls): None then."""
    try:
        return _address(dll, name)
    except AttributeError:
        return None


def slave_handle(block, started_by_master: bool = False) -> Fmi2Slave | None:
    """``FmuBlock.fmi2_slave()``: once started, the co-simulation entry points (FMI 2.0
    fmi2SetReal/GetReal/DoStep or FMI 3.0 fmi3SetFloat64/GetFloat64/DoStep) and value references
    of the block's instance, for a compiled loop to call directly; None where that does not apply
    (model exchange, ports not all Real / Float64, feedthrough, and direct_feedthrough=False, whose
    outputs at t = 0 are computed from the connected inputs set in Initialization Mode: the Python
    master's start does that, ``cosim.engines.start_point``; ``started_by_master``: it did, the
    handle is for the steps after it, ``cosim.engines.compiled_steps``)."""
    interface = block.fmu_interface
    v3 = interface.version.startswith("3")
    float64 = all(p.type == "Float64" for p in (*interface.inputs, *interface.outputs))
    if block._instance is None or (block._bulk is None and not (v3 and float64)) or block.kind != "cs" \
            or block._feeds_through or not (block.direct_feedthrough or started_by_master):
        return None
    dll, bulk = block._instance.dll, block._bulk
    every = 1 if block.sample_time.kind != "discrete" else int(round(block.update_interval / block.communication_step))
    states = [_optional(dll, f) for f in STATE_FUNCTIONS[3 if v3 else 2]]
    if not v3:
        return Fmi2Slave(block._instance.component, *(_address(dll, f) for f in ("fmi2SetReal", "fmi2GetReal",
                                                                                "fmi2DoStep")),
                         bulk[0], bulk[3], every, block.update_interval, 2, bulk[1], bulk[4], *states,
                         _optional(dll, "fmi2SetRealInputDerivatives"))
    ins, outs = ([vr for p in ports for vr in p.value_references] for ports in (interface.inputs, interface.outputs))
    block._vr_arrays = ((ctypes.c_uint * max(1, len(ins)))(*ins), (ctypes.c_uint * max(1, len(outs)))(*outs))
    return Fmi2Slave(block._instance.component, *(_address(dll, f) for f in ("fmi3SetFloat64", "fmi3GetFloat64",
                                                                            "fmi3DoStep")),
                     *block._vr_arrays, every, block.update_interval, 3, len(ins), len(outs), *states)


def model_handle(block) -> Fmi2Model | None:
    """``FmuBlock.fmi2_model()``: once started, the model-exchange entry points (FMI 2.0 or 3.0)
    and value references of the block's instance, for a compiled loop that integrates it with the
    other blocks and locates its events; None where that does not apply (co-simulation, ports not
    all Real / Float64). The block keeps it (``_model``): the loop writes the next time event there."""
    interface = block.fmu_interface
    v3 = interface.version.startswith("3")
    float64 = all(p.type == "Float64" for p in (*interface.inputs, *interface.outputs))
    if block._instance is None or (block._bulk is None and not (v3 and float64)) or block.kind != "me" \
            or block._any_discrete:  # (the loop sets every input at every stage: a discrete one only at events)
        return None
    dll, bulk = block._instance.dll, block._bulk
    if not v3:
        block._model = Fmi2Model(block._instance.component, *(_address(dll, f) for f in MODEL_FUNCTIONS), bulk[0],
                                 bulk[3], block._next_event, 2, bulk[1], bulk[4])
        return block._model
    ins, outs = ([vr for p in ports for vr in p.value_references] for ports in (interface.inputs, interface.outputs))
    block._vr_arrays = ((ctypes.c_uint * max(1, len(ins)))(*ins), (ctypes.c_uint * max(1, len(outs)))(*outs))
    block._model = Fmi2Model(block._instance.component, *(_address(dll, f) for f in MODEL_FUNCTIONS_3),
                             *block._vr_arrays, block._next_event, 3, len(ins), len(outs))
    return block._model
