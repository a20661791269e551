"""An error-controlled communication step (``simulation.step_control``), driven by the Python
master: block by block (interpreted) or around the compiled kernel of the native blocks (hybrid),
where each macro step is one call into the kernel, the co-simulation FMUs stepped there too
(``cosim.engines.compiled_steps``, the same numbers bit for bit) where they allow, else from Python.
The decisions below (estimate, acceptance, next step) are made here alone, for both.

Each macro step H from t is taken twice from the same saved state: once whole, once as two
halves. The coupling signals (every input of the co-simulation units the master steps, every
output of theirs that a block reads, the native blocks' continuous states, which the master
integrates with the units' outputs held) at t + H differ by the estimate
e = max |y_H - y_H/2| / (1 + |y_H/2|). Within the tolerance the two halves are kept; otherwise
every signal, state, block (an FMU's serialised state: ``getFMUstate``/``setFMUstate``), the
event locator, the kernel and the extrapolated inputs' past are restored as ``_saved`` took
them, and the step is retried smaller. The next step is H * clamp(0.9 (tol / e)^(1/2), 0.2, 2)
(the held inputs' error is first order: e ~ H^2), within [min_step, max_step], fitted to land on
every output point (stretched by less than min_step where that is nearer), where the results
are recorded (``simulation.step`` is then the output interval). A step at min_step is taken
even over the tolerance (counted).

A signal that jumps inside the step (a contact closing, friction sticking) differs between the
two runs however small H is: when a retry's difference in a signal has not fallen at least in
proportion to the step, that signal is taken as discontinuous at this step and left out of the
estimate (counted), so the step is not driven down to min_step; it stays out while it is over
the tolerance (a controller's sign term chatters for a while) and comes back once it agrees
again. A rejected step leaves no trace: the run goes on as a run started from the state at that
step's start. FMUs that cannot save their state run the whole diagram at fixed steps, and
``run.json`` says which.
"""

from __future__ import annotations

import dataclasses
import math
import time as clock

import numpy as np

from blocks.base import ModelError
from cosim.core.diagram import BlockDiagram
from cosim.core.result import Result
from cosim.engines.compiled_steps import CompiledSteps, why_not_compiled_steps
from cosim.engines.step import failed_message, interrupted_message, progress_bar, stop_started
from cosim.errors import CosimError
from fmu.importing.block import FmuBlock
from fmu.importing.state import can_serialize

__all__ = ["refuse_sampled", "run_controlled", "step_control_report"]


class _Diverged(Exception):
    pass


def _blocks_that_cannot_save(master) -> list[str]:
    """The FMU blocks whose state a snapshot cannot take (each block is in every rollback's)."""
    return [name for name, block in master.diagram.blocks.items()
            if isinstance(block, FmuBlock) and not can_serialize(block)]


def _coupling_slots(master) -> np.ndarray:
    """The signal indices the co-simulation units read, and those of their outputs that a block
    reads (an output nothing reads couples nothing: its jumps must not set the step)."""
    read = {s for slots in master.input_slots.values() for s in slots if s is not None}
    units = [block for block, *_ in master.updates]
    slots = {s for block in units for port in block.input_ports()
             for s in master.input_slots[(block.name, port.name)] if s is not None}
    for block in units:
        for port in block.output_ports():
            start, size = master.signals[(block.name, port.name)]
            slots |= read.intersection(range(start, start + size))
    return np.array(sorted(slots), dtype=np.intp)


def _discontinuous(errors: np.ndarray, step: float, tried: tuple[float, np.ndarray] | None,
                   jumping: np.ndarray) -> np.ndarray:
    """The signals over the tolerance that jump: ``jumping`` at the last accepted step, or whose
    difference did not fall at least in proportion to the step since the attempt rejected at the
    same t (held inputs: it falls with its square)."""
    over = errors > 1.0
    if tried is None:
        return over & jumping
    previous_step, previous = tried
    return over & (jumping | (errors > previous * (step / previous_step)))


def _saved(master, k: int) -> tuple:
    """The master's snapshot at point k and its extrapolated inputs' past points."""
    return master._snapshot(k), {name: rates.saved() for name, rates in master.input_rates.items()}


def _restore(master, saved: tuple) -> None:
    snapshot, rates = saved
    master._restore(snapshot)
    for name, past in rates.items():
        master.input_rates[name].restore(past)


def _step(master, t: float, h: float) -> None:
    """One macro step of h from t (the outputs at t evaluated): the master's steps 3 and 4 over h,
    then the outputs at t + h."""
    for block, *_ in master.updates:
        block.communication_step = h  # (a co-simulation unit's doStep takes its update interval)
    master.Xs[:] = master.X
    master._advance(t, h, t + h, 1)  # (every unit is due at every point: no sampled block here)
    master.Xs[:] = master.X
    _outputs(master, t + h, 1)


def _outputs(master, t: float, k: int) -> None:
    """Every block's outputs at t: those the master evaluates, then the compiled kernel's (hybrid)."""
    master._outputs(t, k)
    if master.kernel is not None and (failure := master.kernel.outputs(k, t)) is not None:
        master.where[:] = failure[:2]
        raise ModelError(failure[2])


class _PythonSteps:
    """The macro steps on the Python master (block by block, or around the compiled kernel): the
    interface ``run_controlled`` drives (``cosim.engines.compiled_steps.CompiledSteps`` is the other)."""

    stepped_by = "Python master"

    def __init__(self, master) -> None:
        self.master = master

    def save(self, k: int) -> tuple:
        """The run's state at point k."""
        return _saved(self.master, k)

    def restore(self, saved: tuple) -> None:
        _restore(self.master, saved)

    def release(self, saved: tuple) -> None:
        """``saved`` is no longer needed (nothing to free here)."""

    def step(self, t: float, h: float) -> None:
        """One macro step of h from t [s], the outputs at t + h."""
        _step(self.master, t, h)

    def close(self) -> None:
        """Nothing kept outside the blocks."""


def _macro_steps(master):
    """Who takes the macro steps: compiled code where the master asks for it and can (its blocks
    started), else the Python master; and why not compiled code (None: it is)."""
    if not master.compiled_steps:
        return _PythonSteps(master), None
    why = why_not_compiled_steps(master)
    return (_PythonSteps(master), why) if why else (CompiledSteps(master), None)


def refuse_sampled(diagram: BlockDiagram) -> None:
    """A step control cannot vary the step of a diagram with sampled blocks (their hits need fixed steps)."""
    sampled = [name for name, block in diagram.blocks.items() if block.sample_time.kind == "discrete"]
    if sampled:
        raise CosimError(f"simulation.step_control varies the communication step: block '{sampled[0]}' runs "
                         f"sampled (its hits need fixed steps)")


def run_controlled(master, resumed: bool = False, progress: bool = False) -> Result:
    """Run ``master``'s diagram with its simulation's step control (the module docstring);
    ``resumed``: asked to start from, keep or leave behind a snapshot, which it does not yet;
    ``progress``: a bar over the output points on a terminal."""
    if resumed:
        raise ValueError("a step-controlled run neither starts from nor keeps a snapshot yet")
    control = master.sim.step_control
    refuse_sampled(master.diagram)
    cannot = _blocks_that_cannot_save(master)
    if cannot or not master.updates:
        master.sim = dataclasses.replace(master.sim, step_control=None)
        result = master.run(progress=progress)
        why = (f"FMU block(s) {', '.join(cannot)} cannot save their state (canSerializeFMUstate false)"
               if cannot else "no co-simulation unit to couple")
        result.info["step_control"] = {"off": f"fixed steps of {master.h:g} s: {why}"}
        return result
    S, X, h_out, n_out = master.S, master.X, master.h, master.steps
    for rates in master.input_rates.values():
        rates.uniform = False  # (the points are where the steps fall)
    slots = _coupling_slots(master)
    points = master.plan.recorded_points()
    rows, times = np.zeros((len(points), master.record_index.size)), np.zeros(len(points))
    row = 0
    status, message, error = "completed", "", None
    accepted = rejected = forced = discontinuous = 0
    tried = None  # (step, errors) of the attempt rejected at t
    first_forced = None  # where a step at min_step first went over the tolerance
    jumping = np.zeros(slots.size + X.size, dtype=bool)  # left out until back within the tolerance
    smallest, largest = math.inf, 0.0
    h = control.max_step
    t = 0.0
    started_at = clock.perf_counter()
    started = []
    bar = progress_bar(n_out, progress, unit="point")
    macro, why_python = None, None
    try:
        master.start_blocks(started)
        macro, why_python = _macro_steps(master)
        master.Xs[:] = X
        _outputs(master, 0.0, 0)
        if master.events is not None and master.events.initialize(0.0):
            _outputs(master, 0.0, 0)
        k, saved = 0, None
        if master.plan.recorded(0):
            rows[row], times[row], row = S[master.record_index], 0.0, row + 1
        while k < n_out:
            t_next = (k + 1) * h_out
            step = min(h, t_next - t)
            if t_next - (t + step) < control.min_step:  # land on the output point
                step = t_next - t
            if saved is None:  # (a retry starts from the state restored to this snapshot)
                saved = macro.save(k)
            macro.step(t, step)
            whole = np.concatenate((S[slots], X))
            macro.restore(saved)
            macro.step(t, step / 2)
            macro.step(t + step / 2, step / 2)
            halves = np.concatenate((S[slots], X))
            errors = np.abs(whole - halves) / (1.0 + np.abs(halves)) / control.tolerance
            if not np.all(np.isfinite(errors)):
                raise _Diverged(f"a coupling signal is not finite at t = {t + step:.6g} s")
            jumps = _discontinuous(errors, step, tried, jumping)
            estimate = float(np.max(errors, where=~jumps, initial=0.0))
            grow = 2.0 if estimate == 0.0 else min(2.0, max(0.2, 0.9 / math.sqrt(estimate)))
            if estimate <= 1.0 or h <= control.min_step * (1 + 1e-12):
                accepted += 1
                forced += estimate > 1.0
                if estimate > 1.0 and first_forced is None:
                    first_forced = t
                discontinuous += bool(jumps.any())
                smallest, largest = min(smallest, step), max(largest, step)
                t = t_next if step == t_next - t else t + step
                if t == t_next:
                    k += 1
                    if bar is not None:
                        bar.update()
                    if master.plan.recorded(k):
                        rows[row], times[row], row = S[master.record_index], t, row + 1
                h = min(control.max_step, max(control.min_step, step * grow))
                if tried is not None and jumps.any():  # (the jump is behind: back to the step it cut)
                    h = max(h, tried[0])
                macro.release(saved)
                saved, tried, jumping = None, None, jumps
            else:
                rejected += 1
                macro.restore(saved)
                tried = (step, errors)
                h = max(control.min_step, step * min(grow, 0.5))
    except _Diverged as stop:
        status, message = "diverged", str(stop)
    except KeyboardInterrupt:
        status, message = "interrupted", interrupted_message(t)
    except ModelError as exc:
        status, message, error = "failed", failed_message(master.where[0], master.where[1], str(exc)), exc
    finally:
        if macro is not None:
            macro.close()  # (its FMU states, before the FMUs stop)
        status, message, error = stop_started(started, status, message, error)
        if bar is not None:
            bar.close()
    info = {"step_control": {"tolerance": control.tolerance, "accepted": accepted, "rejected": rejected,
                             "discontinuous": discontinuous, "at_min_step_over_tolerance": forced,
                             "first_at_min_step_over_tolerance": first_forced, "min_step": control.min_step,
                             "smallest_step": smallest if accepted else None, "largest_step": largest}}
    if master.events is not None:
        info.update(events=len(master.events.times), event_log=list(master.events.log))
    if master.start_info:
        info["initialization"] = master.start_info
    if master.kernel is not None and macro is not None:
        info["external_blocks_stepped_by"] = macro.stepped_by if why_python is None else \
            f"{macro.stepped_by} (simulation.step_control: {why_python})"
    return Result(times[:row], rows[:row], master.signal_infos, status=status, message=message,
                  wall_time=clock.perf_counter() - started_at, error=error, info=info)


def step_control_report(control: dict | None, verbose: bool = False) -> list[str]:
    """What a terminal says of a run's ``info["step_control"]``: that it was off and why, where a
    step at min_step first went over the tolerance, and (``verbose``) the step counts."""
    if not control:
        return []
    if "off" in control:
        return [f"  step control off: {control['off']}"]
    lines = []
    if control["at_min_step_over_tolerance"]:
        lines.append(f"  step control: {control['at_min_step_over_tolerance']} step(s) at min_step "
                     f"{control['min_step']:g} s over the tolerance {control['tolerance']:g}, the first at t = "
                     f"{control['first_at_min_step_over_tolerance']:.6g} s (a smaller "
                     f"simulation.step_control.min_step meets it there, at a cost)")
    if verbose:
        lines.append(f"  step control: {control['accepted']} steps accepted, {control['rejected']} rejected, "
                     f"{control['discontinuous']} with a jump left out; steps {control['smallest_step']:.3g} .. "
                     f"{control['largest_step']:.3g} s")
    return lines
