"""The macro steps of a step-controlled hybrid run in compiled code (``cosim.engines.step_control``
drives them): each macro step is one call into the diagram's library (``cosim_macro_step``), which
steps the co-simulation FMUs through their handles (fmi2SetReal, fmi2SetRealInputDerivatives
where the inputs are extrapolated and the FMU takes them, else the inputs' mean over the step,
fmi2DoStep, fmi2GetReal) and the compiled blocks (updates, the
states over the step, outputs) on the Python master's own arrays, in the order the master's macro
step makes the same calls: the same numbers, bit for bit, and the same step decisions.

A snapshot (a rejected step's rollback) copies the master's signals and states, the kernel's
modes, rates and event state, the extrapolated inputs' past points, and every FMU's state
(fmi2GetFMUstate into a state kept for reuse, not serialised); FMUs that cannot save their state
never get here (the step control runs fixed steps then). The extrapolated inputs' rates are
formed in Python (``cosim.engines.input_rates``, as the master forms them) and handed over in
arrays the handles point into.
"""

from __future__ import annotations

import ctypes

import numpy as np

from blocks.base import ModelError
from cosim.engines.codegen.c import CALLS
from cosim.engines.codegen.event_state import ARRAYS, SCALARS
from fmu.importing.input_derivatives import interpolates_inputs
from fmu.importing.slave import Fmi2Slave

__all__ = ["CompiledSteps", "why_not_compiled_steps"]


def why_not_compiled_steps(master) -> str | None:
    """None when the compiled macro steps can run ``master``'s step-controlled run (its blocks
    started), else why the Python master steps the units: every unit must be a co-simulation FMU
    the compiled loop can call once the master started it (``fmi2_slave()``), with its FMU state
    calls."""
    kernel = master.kernel
    if kernel is None:
        return "no compiled kernel (engine=interpreted)"
    if master.events is not None:
        return "a block outside the compiled kernel has events the Python master locates"
    names = kernel.model.manifest.get("externals", [])
    if sorted(names) != sorted(block.name for block, *_ in master.updates):
        return "an external block is not a co-simulation unit stepped at every point"
    for name in names:
        block = master.diagram.blocks[name]
        handle = block.fmi2_slave(started_by_master=True) if hasattr(block, "fmi2_slave") else None
        if handle is None:
            return f"block '{name}' cannot be called from the compiled loop (not a co-simulation FMU with " \
                   "Real / Float64 ports and no direct feedthrough)"
        if not (handle.get_state and handle.set_state and handle.free_state):
            return f"FMU block '{name}' has no FMU state calls (fmi2GetFMUstate / fmi2SetFMUstate)"
        if name in master.input_rates and interpolates_inputs(block) and not handle.set_derivatives:
            return f"FMU block '{name}' says it takes input derivatives but has no fmi2SetRealInputDerivatives"
    return None


class _Snapshot:
    """One rollback point: copies of the arrays, the event state, the rates' past, the FMU states."""

    def __init__(self, arrays: tuple[np.ndarray, ...], events, n_slaves: int) -> None:
        self.arrays = tuple(a.copy() for a in arrays)
        self.scalars = np.zeros(len(SCALARS))
        self.event_arrays = {name: events.arrays[name].copy() for name in ARRAYS}
        self.rates: dict = {}
        self.fmu = (ctypes.c_void_p * max(1, n_slaves))()  # (NULL: the FMU allocates it at the first save)


class CompiledSteps:
    """A step-controlled hybrid run's macro steps in one C call each (``step_control`` calls
    ``save``, ``restore``, ``release``, ``step`` and, before the blocks stop, ``close``); built
    once the blocks have started (``why_not_compiled_steps`` None)."""

    stepped_by = "compiled loop"

    def __init__(self, master) -> None:
        self.master = master
        kernel = self.kernel = master.kernel
        self.lib = kernel.model._lib
        self.names = list(kernel.model.manifest.get("externals", []))
        blocks = [master.diagram.blocks[name] for name in self.names]
        self.versions = [int(block.fmu_interface.version[0]) for block in blocks]
        handles = [block.fmi2_slave(started_by_master=True) for block in blocks]
        views = {block.name: (u, gathers) for block, _, u, gathers, _ in master.updates}
        self._rates = []  # (InputRates, the unit's inputs, their gathers, the array its handle points into)
        for name, handle in zip(self.names, handles):
            if name in master.input_rates:
                n_in = int(handle.n_in_vr)
                into = np.zeros(2 * max(1, n_in))
                handle.rates = into.ctypes.data_as(ctypes.POINTER(ctypes.c_double))
                if not interpolates_inputs(master.diagram.blocks[name]):
                    handle.set_derivatives = None  # (its inputs set to their mean over the step instead)
                self._rates.append((master.input_rates[name], *views[name], into, n_in))
        self.slaves = (Fmi2Slave * max(1, len(handles)))(*handles)
        self.failed = np.full(3, -1, dtype=np.int64)  # which slave, which call, the status
        self.t_failure = ctypes.c_double(0.0)
        self._tail = (ctypes.byref(self.t_failure),)  # (built once: the hot call converts nothing it need not)
        self._failed_at = self.failed.ctypes.data
        self._state = (master.S, master.X, master.D, kernel.r, kernel.events.m)
        manifest = kernel.model.manifest
        # the event state changes only with located events or loops in the kernel: else it is not copied
        self._events_change = bool(manifest.get("event_blocks") or manifest.get("loops"))
        self._pool: list[_Snapshot] = []  # released snapshots, their FMU states reused
        self._made: list[_Snapshot] = []  # every snapshot, to free its FMU states at the end

    # -- the rollback ------------------------------------------------------------------------------
    def save(self, k: int) -> _Snapshot:
        """The run's state at point k (``k`` names the time of a failed call's message)."""
        events = self.kernel.events
        if self._pool:
            snap = self._pool.pop()
        else:
            snap = _Snapshot(self._state, events, len(self.names))
            self._made.append(snap)
        for kept, now in zip(snap.arrays, self._state):
            np.copyto(kept, now)
        if self._events_change:
            snap.scalars[:] = [getattr(events.struct, name) for name in SCALARS]
            for name in ARRAYS:
                if snap.event_arrays[name].shape == events.arrays[name].shape:
                    np.copyto(snap.event_arrays[name], events.arrays[name])
                else:  # (the log grew since this snapshot was made)
                    snap.event_arrays[name] = events.arrays[name].copy()
        snap.rates = {name: rates.saved() for name, rates in self.master.input_rates.items()}
        self._slave_states(snap, 0, k * self.master.h)
        return snap

    def restore(self, snap: _Snapshot) -> None:
        """Back to ``snap``: arrays, event state, rates' past and FMU states as ``save`` took them."""
        events = self.kernel.events
        for now, kept in zip(self._state, snap.arrays):
            np.copyto(now, kept)
        if not self._events_change:
            pass
        elif all(snap.event_arrays[name].shape == events.arrays[name].shape for name in ARRAYS):
            for name, value in zip(SCALARS, snap.scalars.tolist()):
                setattr(events.struct, name, value)
            for name in ARRAYS:
                np.copyto(events.arrays[name], snap.event_arrays[name])
        else:  # the log grew since: back to the saved one, as EventState.restore does
            events.restore({"events_scalars": snap.scalars, **{f"events_{n}": a for n, a in snap.event_arrays.items()}})
            self.kernel._located()
        for name, past in snap.rates.items():
            self.master.input_rates[name].restore(past)
        self._slave_states(snap, 1, self.master.where[1])

    def release(self, snap: _Snapshot) -> None:
        """``snap`` is no longer needed: its room (and FMU states) serve the next ``save``."""
        self._pool.append(snap)

    def close(self) -> None:
        """Free the FMU states (before the FMUs stop)."""
        for snap in self._made:
            self.lib.cosim_slave_states(self.slaves, len(self.names), ctypes.addressof(snap.fmu), 2)
        self._made, self._pool = [], []

    def _slave_states(self, snap: _Snapshot, what: int, t: float) -> None:
        failed = self.lib.cosim_slave_states(self.slaves, len(self.names), ctypes.addressof(snap.fmu), what)
        if failed >= 0:
            name = self.names[failed]
            call = ("fmi2GetFMUstate", "fmi2SetFMUstate")[what] if self.versions[failed] == 2 else \
                ("fmi3GetFMUState", "fmi3SetFMUState")[what]
            self.master.where[:] = [name, t]
            raise self.master.diagram.blocks[name].slave_error(call, t, 3)

    # -- a macro step ------------------------------------------------------------------------------
    def step(self, t: float, h: float) -> None:
        """One macro step of h from t [s] (the outputs at t evaluated), the outputs at t + h."""
        master, kernel = self.master, self.kernel
        master.Xs[:] = master.X  # (exact input rates read the stage state, as in the master's step)
        for rates, u, gathers, into, n_in in self._rates:
            master.gather(gathers)
            first, second = rates.rates(t, u)
            into[:n_in], into[n_in:2 * n_in] = first, second
        struct = kernel.events.struct
        if struct.rows * 2 > struct.capacity:
            kernel.events.grow()
            kernel._located()
        failure = self.lib.cosim_macro_step(t, h, kernel._x, kernel._d, kernel._p, kernel._r, kernel._S, kernel._ev,
                                            kernel._kept, *self._tail, kernel._m, kernel._events,
                                            *kernel.events.loop_settings, self.slaves, self._failed_at)
        if self.failed[0] >= 0:
            which, call, status = (int(v) for v in self.failed)
            name, at = self.names[which], self.t_failure.value
            master.where[:] = [name, at]
            raise master.diagram.blocks[name].slave_error(CALLS[self.versions[which]][call], at, status)
        if failure != -1:
            block, at, text = kernel._failure(failure, self.t_failure.value)
            master.where[:] = [block, at]
            raise ModelError(text)
