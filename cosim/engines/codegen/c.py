"""The compiled engine: a diagram whose blocks all have a symbolic form (``equations()``) as one
C loop (``c_source``), compiled with gcc -O2 and called through ctypes, 20,000 communication
points a call so that Ctrl-C stops it between calls with the rows kept."""

from __future__ import annotations

import ctypes
import os
import subprocess
from pathlib import Path

import numpy as np

from cosim.core.diagram import BlockDiagram
from cosim.engines.codegen.c_source import c_source
from cosim.engines.codegen.lowering import lower
from cosim.engines.codegen.model import FAILURES, EventState, GeneratedModel, Outcome, Values
from cosim.engines.step import failed_message
from cosim.errors import CosimError
from fmu.importing.slave import Fmi2Model, Fmi2Slave

__all__ = ["RUNTIME", "CompiledModel"]

#: the C runtime every generated library and exported FMU is built on
RUNTIME = Path(__file__).resolve().parents[1] / "runtime"

#: the FMI calls of external blocks by FMI version, in the order of the codes the loop reports (c_externals)
CALLS = {2: ("fmi2GetReal", "fmi2SetReal", "fmi2DoStep", "fmi2SetTime", "fmi2SetContinuousStates",
             "fmi2GetDerivatives", "fmi2CompletedIntegratorStep", "fmi2EnterEventMode", "fmi2NewDiscreteStates",
             "fmi2EnterContinuousTimeMode", "fmi2GetContinuousStates", "fmi2GetEventIndicators",
             "fmi2SetRealInputDerivatives"),
         3: ("fmi3GetFloat64", "fmi3SetFloat64", "fmi3DoStep", "fmi3SetTime", "fmi3SetContinuousStates",
             "fmi3GetContinuousStateDerivatives", "fmi3CompletedIntegratorStep", "fmi3EnterEventMode",
             "fmi3UpdateDiscreteStates", "fmi3EnterContinuousTimeMode", "fmi3GetContinuousStates",
             "fmi3GetEventIndicators", "input derivatives (FMI 3.0 has none)")}


class CompiledModel(GeneratedModel):
    """A diagram's structure compiled to one shared library (C, gcc)."""

    engine = "compiled"
    suffix = ".so"
    #: communication points per call into the library: Ctrl-C is honoured between calls
    CHUNK = 20_000

    def _generate(self, diagram: BlockDiagram) -> tuple[str, dict]:
        lowered = lower(diagram)
        return c_source(diagram.name, lowered, lowered.held()), lowered.manifest()

    def _build(self, source: str, artefact: Path, temporary: Path) -> None:
        c_file = artefact.with_suffix(f".{os.getpid()}.c")  # processes compiling the same key (sweep workers)
        c_file.write_text(source)
        try:
            done = subprocess.run(["gcc", "-O2", "-shared", "-fPIC", "-std=c99", "-I", str(RUNTIME), "-o",
                                   str(temporary), str(c_file), "-lm"], capture_output=True, text=True)
        except FileNotFoundError:
            raise CosimError("the compiled engine needs gcc on PATH; engine='python' runs without a compiler") from None
        if done.returncode != 0:
            raise CosimError(f"compiling diagram '{self.diagram.name}' failed:\n{done.stderr.strip()}")
        c_file.replace(artefact.with_suffix(".c"))  # kept beside the library, to read

    def _load(self, artefact: Path) -> None:
        lib = self._lib = ctypes.CDLL(str(artefact))
        real = np.ctypeslib.ndpointer(dtype=np.float64, flags="C_CONTIGUOUS")
        index = np.ctypeslib.ndpointer(dtype=np.int64, flags="C_CONTIGUOUS")
        long, double, address = ctypes.c_long, ctypes.c_double, ctypes.c_void_p
        events = ctypes.c_void_p  # a CrEvents (EventState.pointer)
        lib.cosim_run.argtypes = [real, real, real, index, real, long, long, long, double, long, index, long, real,
                                  long, real, ctypes.POINTER(long), ctypes.POINTER(double), real, real, events, double,
                                  long, ctypes.POINTER(Fmi2Slave), ctypes.POINTER(Fmi2Model), address]
        lib.cosim_constants.argtypes = [address] * 5
        lib.cosim_outputs.argtypes = [long, double, *[address] * 8, events, double, long]
        lib.cosim_step.argtypes = [long, double, *[address] * 6, double, double, address, ctypes.POINTER(double),
                                   address, events, double, long]
        lib.cosim_macro_step.argtypes = [double, double, *[address] * 7, ctypes.POINTER(double), address, events,
                                         double, long, ctypes.POINTER(Fmi2Slave), address]
        lib.cosim_slave_states.argtypes = [ctypes.POINTER(Fmi2Slave), long, address, long]
        for entry in (lib.cosim_run, lib.cosim_constants, lib.cosim_outputs, lib.cosim_step, lib.cosim_macro_step,
                      lib.cosim_slave_states):
            entry.restype = long

    def _execute(self, values: Values, steps, h, record_every, record, rows, kept, slaves,
                 events: EventState, first: int = 0, S: np.ndarray | None = None) -> Outcome:
        failure, t_failure = ctypes.c_long(-1), ctypes.c_double(0.0)
        x, d, p, ev, r = values.x, values.d, values.p, values.every, values.r
        if S is None:
            S = np.zeros(max(1, self.manifest["n_y"]))  # kept across chunks: held outputs live here
        common = (h, record_every, record, len(record), rows)
        if slaves is not None:  # each external block's handle in its kind's array, a blank in the other
            handles = (Fmi2Slave * max(1, len(slaves)))(*(s if isinstance(s, Fmi2Slave) else Fmi2Slave()
                                                          for s in slaves))
            models = (Fmi2Model * max(1, len(slaves)))(*(s if isinstance(s, Fmi2Model) else Fmi2Model()
                                                         for s in slaves))
            slave_failure = np.full(3, -1, dtype=np.int64)  # which slave, which call, the status
        pointer = ctypes.c_void_p
        constants = self._lib.cosim_constants(*(pointer(a.ctypes.data) for a in (d, p, r, S, kept)))
        if constants >= 0:
            return Outcome(0, constants, 0.0)
        row = 0
        before = (first - 1) // record_every + 1 if first else 0  # recorded points before the first
        try:
            while first <= steps:
                last = min(steps, first + self.CHUNK - 1)
                due = last // record_every + 1 + (1 if last == steps and steps % record_every else 0) - before
                located = (events.m, ctypes.cast(events.pointer, ctypes.c_void_p), events.loop_settings)
                if slaves is None:
                    row = self._lib.cosim_run(x, d, p, ev, r, first, last, steps, *common, row, S,
                                              ctypes.byref(failure), ctypes.byref(t_failure), kept, located[0],
                                              located[1], *located[2], None, None, None)
                else:
                    row = self._lib.cosim_run(x, d, p, ev, r, first, last, steps, *common, row, S,
                                              ctypes.byref(failure), ctypes.byref(t_failure), kept, located[0],
                                              located[1], *located[2], handles, models,
                                              slave_failure.ctypes.data)
                    for model, slave in zip(models, slaves):  # the time events the loop found
                        if isinstance(slave, Fmi2Model):
                            slave.next_event = model.next_event
                    if slave_failure[0] >= 0:
                        which, call, status = (int(v) for v in slave_failure)
                        name = self.manifest["externals"][which]
                        what = CALLS[int(self.diagram.blocks[name].fmu_interface.version[0])][call]
                        error = self.diagram.blocks[name].slave_error(what, t_failure.value, status)
                        return Outcome(row, -1, t_failure.value, "failed", failed_message(name, t_failure.value,
                                                                                          str(error)))
                if failure.value == FAILURES["log_full"]:  # a larger log, and on from that step
                    events.grow()
                    first, failure.value = int(events.struct.resume), -1
                    continue
                if failure.value != -1 or row < due:
                    break
                first = last + 1
        except KeyboardInterrupt:
            return Outcome(row, -1, first * h, "interrupted")
        return Outcome(row, failure.value, t_failure.value)
