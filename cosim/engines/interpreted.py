"""The interpreted engine: the reference semantics. It executes the step of
``cosim.engines.step`` block by block, calling each block's ``outputs``, ``update`` and
``derivatives`` on pre-allocated views (ports are slices of one signal vector; inputs are views
of their sources or gathered by precomputed index arrays), so any block runs here: FMUs, plain
Python blocks. Build time does the planning; ``run`` only executes it.
"""

from __future__ import annotations

import dataclasses
import math
import time as clock
from dataclasses import dataclass

import numpy as np

from blocks.base import Block, ModelError
from cosim.core.diagram import BlockDiagram, Simulation
from cosim.core.layout import signal_layout, view_range
from cosim.core.result import Result
from cosim.core.snapshot import SimulationState
from cosim.engines.events import EventLocator
from cosim.engines.hybrid import Kernel
from cosim.engines.input_rates import plan_input_rates
from cosim.engines.loops import (
    LoopSolver,
    LoopStep,
    feedthrough_jacobian,
    feedthrough_open,
    loop_statistics,
    with_loops,
)
from cosim.engines.master_state import master_restore, master_snapshot
from cosim.engines.start_point import propagate_start_values
from cosim.engines.step import (
    failed_message,
    held_signals,
    interrupted_message,
    plan_step,
    progress_bar,
    stop_started,
    where_not_finite,
)
from cosim.engines.step_control import run_controlled

__all__ = ["Master"]


@dataclass
class _Eval:
    """One block's evaluation: its equations, state view, input views and output views."""

    name: str
    block: Block
    x: np.ndarray
    u: tuple[np.ndarray, ...]
    y: tuple[np.ndarray, ...]
    gathers: tuple[tuple[np.ndarray, np.ndarray, np.ndarray], ...]
    every: int  # evaluate at steps k with k % every == 0 (1: every step, 0: never after start)
    continuous: bool  # its states join the ODE
    at_stages: bool  # also evaluated at the solver's stages


class _Stop(Exception):
    def __init__(self, status: str, message: str) -> None:
        self.status = status
        self.message = message


class Master:
    """Plans a diagram once, then runs it with ``run()``."""

    def __init__(self, diagram: BlockDiagram, simulation: Simulation, kernel=None,
                 compiled_steps: bool = False) -> None:
        """``kernel``: a ``cosim.engines.codegen.c.CompiledModel`` built with ``hybrid=True``;
        the blocks it compiles then run in it (outputs and updates at t_k and whole RK steps),
        in place on this master's signals and states, and the master steps only the others;
        ``compiled_steps``: under step control, each macro step in one call into it, the FMUs too
        where they allow (``cosim.engines.compiled_steps``)."""
        self.diagram, self.compiled_steps = diagram, compiled_steps
        self.sim = simulation
        self.plan = plan_step(diagram, simulation)
        self.h = self.plan.h
        self.steps = self.plan.steps
        self._build()
        self.where = ["?", 0.0]  # the block and time being evaluated, for a stop's message
        self.k = 0  # the communication point being evaluated
        self.start_info: dict = {}  # what the last start propagated (start_blocks)
        self.kernel = None
        inside: set[str] = set()
        if kernel is not None:
            self.kernel = Kernel(kernel, diagram, self.S, self.X, self.D)
            inside = self.kernel.names
            self.evals = [e for e in self.evals if e.name not in inside]
            self.constant_evals = [e for e in self.constant_evals if e.name not in inside]
            self.minor_evals = [e for e in self.minor_evals if e.name not in inside]
            self.continuous_evals = [e for e in self.continuous_evals if e.name not in inside]
            self.derivs = [d for d in self.derivs if d[0].name not in inside]
            self.updates = [u for u in self.updates if u[0].name not in inside]
            self.completions = [c for c in self.completions if c[0].name not in inside]
            # (the kernel solves its own loops; no loop has a block outside it: those are held, not feedthrough)
            for name in ("program", "stage_program"):
                setattr(self, name, [p for p in getattr(self, name) if (p.name not in inside if type(p) is _Eval
                                                                        else p.steps[0].block not in inside)])
        self.events = self._event_locator(inside)  # the kernel locates its blocks' events itself

    # -- planning --------------------------------------------------------------------------------
    def _build(self) -> None:
        """Views of the signal vector S, the continuous state X (its stage copy Xs, the stage
        derivatives K) and the discrete state D for every block, in the plan's order; the
        evaluations at t_k and at the stages (a block may be evaluated more than once), with
        the algebraic loops' solvers over their spans."""
        d, plan = self.diagram, self.plan
        shared = signal_layout(d)
        self.signals = shared.signals
        self.input_slots = shared.slots  # input element -> signal index
        self.S = np.zeros(shared.size)
        n_x = sum(d.blocks[name].initial_state().size for name in plan.continuous)
        n_d = sum(d.blocks[t.name].initial_state().size for t in plan.blocks if not t.continuous)
        self.X, self.D = np.zeros(n_x), np.zeros(n_d)
        self.Xs = self.X.copy()
        self.K = [np.zeros_like(self.X) for _ in plan.weights]
        self.state_names: list[tuple[str, str]] = []
        self.discrete_state_names: list[tuple[str, str]] = []
        derivs, starts, completions = [], [], []
        self._x_views: dict[str, np.ndarray] = {}  # each continuous block's part of X
        updates: dict[str, tuple] = {}
        due = {t.name: t for t in plan.updates}
        views: dict[str, tuple] = {}
        x_at = d_at = 0
        for timing in plan.blocks:
            name = timing.name
            block = d.blocks[name]
            inputs, gathers = self._inputs(name, block, shared.slots)
            outputs = tuple(self.S[a:a + s] for a, s in (self.signals[(name, p.name)] for p in block.output_ports()))
            n = block.initial_state().size
            if timing.continuous:
                x, x_at = self.Xs[x_at:x_at + n], x_at + n
                starts.append((block, self.X[x_at - n:x_at]))
                self._x_views[name] = self.X[x_at - n:x_at]
                if n:
                    derivs.append((block, x, inputs, gathers, [k[x_at - n:x_at] for k in self.K]))
                if type(block).on_step_completed is not Block.on_step_completed:
                    completions.append((block, self.X[x_at - n:x_at]))
                self.state_names += [(name, s) for s in block.state_names()]
            else:
                x, d_at = self.D[d_at:d_at + n], d_at + n
                starts.append((block, x))
                self.discrete_state_names += [(name, s) for s in block.state_names()]
                if name in due:
                    updates[name] = (block, x, inputs, gathers, due[name])
            views[name] = (block, x, inputs, outputs, gathers)
        evals = [_Eval(t.name, *views[t.name][:2], *views[t.name][2:4], views[t.name][4], t.every, t.continuous,
                       t.at_stages) for t in plan.outputs]
        self.evals = evals
        self.constant_evals = [_Eval(t.name, *views[t.name][:2], *views[t.name][2:4], views[t.name][4], t.every,
                                     t.continuous, t.at_stages) for t in plan.constants]
        self.minor_evals = [e for e, t in zip(evals, plan.outputs) if t.at_stages and t.after is None]
        self.continuous_evals = [next(e for e in evals if e.name == t.name) for t in plan.blocks if t.continuous]
        self.derivs = derivs
        self.updates = [updates[t.name] for t in plan.updates]
        self.starts = starts  # (block, where its initial state goes)
        self.completions = completions
        columns, self.signal_infos = shared.recorded(d)
        self.record_index = np.array(columns, dtype=np.intp)
        self.loops = [self._loop_solver(loop, evals) for loop in plan.loops]
        self.stage_loops = [self._loop_solver(loop, self.minor_evals) for loop in plan.stage_loops]
        self.program = with_loops(evals, plan.loops, self.loops)
        self.stage_program = with_loops(self.minor_evals, plan.stage_loops, self.stage_loops)
        self.input_rates = plan_input_rates(self, views) if self.sim.input_extrapolation else {}
        self._views = views  # (block, x, inputs, outputs, gathers) by name

    def _loop_solver(self, loop, evals: list[_Eval]) -> LoopSolver:
        """A loop's solver over ``evals[span]``: each step evaluates its block where it is due (at
        the point being evaluated, ``self.k``) and gives its dy/du by the inputs that come from
        inside the loop."""
        first, stop = loop.span
        span = evals[first:stop]
        written = {i for e in span for view in e.y for i in range(*view_range(self.S, view))}
        torn = []
        for block, port, index in loop.tears:
            start, size = self.signals[(block, port)]
            torn += [start + index] if index is not None else list(range(start, start + size))
        inside = written | set(torn)
        steps = []
        for e in span:
            slots = [s for port in e.block.input_ports() for s in self.input_slots[(e.name, port.name)]]
            columns = tuple(j for j, s in enumerate(slots) if s in inside)
            outputs = [i for view in e.y for i in range(*view_range(self.S, view))]
            reads = tuple(j for j, s in enumerate(slots) if s in set(torn))
            steps.append(LoopStep(e.name, lambda e=e: self._evaluate(e), [slots[j] for j in columns], outputs,
                                  lambda e=e, c=columns: feedthrough_jacobian(e.block, self.where[1], e.x, e.u, c),
                                  lambda e=e: e.every == 1 or (e.every > 0 and self.k % e.every == 0),
                                  lambda e=e, c=reads: feedthrough_open(e.block, self.where[1], e.x, e.u, c)))
        return LoopSolver(loop.text, torn, steps, self.sim.loop_tolerance, self.sim.loop_max_iterations)

    def _evaluate(self, e: _Eval) -> None:
        """One block's outputs at the time ``where`` names."""
        S, where = self.S, self.where
        where[0] = e.name
        for buffer, pos, idx in e.gathers:
            buffer[pos] = S[idx]
        for view, value in zip(e.y, e.block.outputs(where[1], e.x, e.u)):
            view[:] = value

    def _outputs(self, t: float, k: int) -> None:
        """1. The outputs at t_k, the loops solved where they are."""
        S, where = self.S, self.where
        self.k = k
        where[1] = t
        for e in self.program:
            if type(e) is not _Eval:
                e.solve(S, t)
            elif e.every == 1 or (e.every and k % e.every == 0):  # Timing.due, inlined: the hot loop
                where[0] = e.name
                for buffer, pos, idx in e.gathers:
                    buffer[pos] = S[idx]
                for view, value in zip(e.y, e.block.outputs(t, e.x, e.u)):
                    view[:] = value

    def _event_locator(self, inside: set[str]) -> EventLocator | None:
        """Event location where a continuous block can have events (modes, a model-exchange FMU)."""
        blocks = [(e.name, e.block, e.x, self._x_views[e.name], e.u, e.gathers) for e in self.continuous_evals
                  if e.block.has_state_events() and e.at_stages and e.name not in inside]
        return EventLocator(self, blocks, self.sim.event_tolerance, held_signals(self.diagram, self.plan)) \
            if blocks else None

    def _inputs(self, name: str, block: Block, slots: dict) -> tuple[tuple, tuple]:
        """Each input port as a view of S where its elements are contiguous there, else a
        buffer (filled with the port's default) and a gather (buffer, positions, S indices)."""
        inputs, gathers = [], []
        for port in block.input_ports():
            where = slots[(name, port.name)]
            first = where[0]
            if first is not None and where == list(range(first, first + port.size)):
                inputs.append(self.S[first:first + port.size])
                continue
            buffer = np.broadcast_to(np.asarray(port.default if port.default is not None else 0.0, dtype=float),
                                     (port.size,)).copy()
            pos = np.array([i for i, s in enumerate(where) if s is not None], dtype=np.intp)
            idx = np.array([s for s in where if s is not None], dtype=np.intp)
            if pos.size:
                gathers.append((buffer, pos, idx))
            inputs.append(buffer)
        return tuple(inputs), tuple(gathers)

    # -- running ---------------------------------------------------------------------------------
    def run(self, progress: bool = False, keep_started: bool = False, start: SimulationState | None = None,
            keep_state: bool = False) -> Result:
        """Simulate; always returns a Result, with status and message when it stopped early.

        ``keep_started`` leaves the blocks started (FMU instances alive) at the final state, for
        analysis at that point (``cosim.analysis.linearize``); call ``stop_blocks()`` afterwards.
        ``start``: go on from that snapshot's communication point; ``keep_state``: the result's
        ``state`` is the snapshot at the last point (``cosim.core.snapshot``)."""
        if self.sim.step_control is not None:  # (cosim.engines.step_control)
            return run_controlled(self, resumed=start is not None or keep_state or keep_started, progress=progress)
        plan = dataclasses.replace(self.plan, steps=self.steps)  # callers may run to another point
        S, X, Xs, h = self.S, self.X, self.Xs, self.h
        first = 0 if start is None else start.k
        points = [p for p in plan.recorded_points() if p >= first]
        rows = np.zeros((len(points), self.record_index.size))
        times = np.zeros(len(points))
        row = 0
        ridx = self.record_index
        kernel, events = self.kernel, self.events
        status, message, error, state = "completed", "", None, None
        bar = progress_bar(self.steps + 1, progress)
        chunk = max(1, self.steps // 200)
        current, now = "?", 0.0
        done = 0
        started = clock.perf_counter()
        k = 0
        started_blocks: list[Block] = []
        errstate = np.errstate(over="ignore", invalid="ignore", divide="ignore")  # divergence is checked
        errstate.__enter__()
        try:
            try:
                self.start_blocks(started_blocks, start)
            finally:
                current, now = self.where
            for k in range(first, self.steps + 1):
                t = now = k * h
                Xs[:] = X
                try:
                    self._outputs(t, k)  # 1. outputs
                finally:
                    current = self.where[0]
                if kernel is not None and (failure := kernel.outputs(k, t)) is not None:
                    current, now, text = failure
                    raise ModelError(text)
                if k == 0 and events is not None:
                    try:
                        settled = events.initialize(t)
                    finally:
                        current, now = self.where
                    if settled:  # the modes settled: the outputs again
                        try:
                            self._outputs(t, k)
                        finally:
                            current = self.where[0]
                if not math.isfinite(S.sum() + X.sum() + self.D.sum()) and not self._finite():
                    raise _Stop("diverged", self._where_not_finite(t))
                if plan.recorded(k):  # 2. record
                    np.take(S, ridx, out=rows[row])
                    times[row] = t
                    row += 1
                done = row
                if k == self.steps:
                    break
                try:  # 3. the updates due, 4. the states to t_k+1
                    self._advance(t, h, (k + 1) * h, k)
                finally:
                    current, now = self.where
                if bar is not None and k % chunk == 0:
                    bar.update(k + 1 - bar.n)
            if keep_state:
                try:
                    state = self._snapshot(k)
                finally:
                    current, now = self.where
        except _Stop as stop:
            status, message = stop.status, stop.message
        except KeyboardInterrupt:
            status, message = "interrupted", interrupted_message(now)
        except ModelError as exc:
            status, message, error = "failed", failed_message(current, now, str(exc)), exc
        except OverflowError as exc:  # Python float arithmetic raising where numpy would give inf
            status, message, error = "diverged", f"block '{current}' overflowed at t = {now:.6g} s: {exc}", exc
        except Exception as exc:
            status = "failed"
            message = f"block '{current}' raised {type(exc).__name__} at t = {now:.6g} s: {exc}"
            error = exc
        finally:
            errstate.__exit__(None, None, None)
            to_stop = started_blocks if not keep_started or status != "completed" else []
            self.started_blocks = [] if to_stop else started_blocks
            status, message, error = stop_started(to_stop, status, message, error)
            if bar is not None:
                bar.update((bar.total if status == "completed" else k) - bar.n)
                bar.close()
        wall = clock.perf_counter() - started
        info = {} if events is None else {"events": len(events.times), "event_log": list(events.log)}
        if self.start_info:  # (cosim.engines.start_point)
            info["initialization"] = self.start_info
        if self.loops or self.stage_loops:
            info["loops"] = self._loop_info()
        if kernel is not None:
            info.update(kernel.info())
        return Result(times[:done], rows[:done], self.signal_infos, status=status, message=message,
                      wall_time=wall, error=error, info=info, state=state)

    def start_blocks(self, started: list[Block], start: SimulationState | None = None) -> None:
        """Start the blocks (each appended to ``started``, to be stopped), go to ``start``'s point,
        then the constant blocks' outputs, the compiled kernel's too, then the values at t = 0
        propagated into the blocks whose start is left open (``cosim.engines.start_point``; not
        over a restored state); ``where`` names the block and time for a stop's message."""
        where, opened, self.start_info = self.where, [], {}
        propagate = self.sim.initialization == "propagate" and start is None
        for block, x0 in self.starts:
            where[:] = [block.name, 0.0]
            if not propagate:
                block.start(self.h)
            elif block.begin_start(self.h):
                opened.append(tuple(self._views[block.name][i] for i in (0, 1, 2, 4)))  # block, x, u, gathers
            started.append(block)
            x0[:] = block.initial_state()
        if start is not None:
            self._restore(start)
        self.Xs[:] = self.X
        for e in self.constant_evals:
            where[:] = [e.name, 0.0]
            self.gather(e.gathers)
            for view, value in zip(e.y, e.block.outputs(0.0, e.x, e.u)):
                view[:] = value
        if self.kernel is not None and (failure := self.kernel.constants()) is not None:
            where[:] = failure[:2]
            raise ModelError(failure[2])
        self.start_info = {"propagated_into": [b.name for b, *_ in opened],
                           "passes": propagate_start_values(self, opened)} if opened else {}
        for block, *_ in opened:
            where[:] = [block.name, 0.0]
            block.end_start()

    def _advance(self, t: float, h: float, t_next: float, k: int) -> None:
        """3. the updates due at point k (their inputs' rates given where extrapolated), 4. the
        states from t over h to t_next (in the kernel, between located events, or one Runge-Kutta
        step), the completed-step calls; ``where`` names the block and time for a stop's message."""
        where = self.where
        for block, x, u, gathers, timing in self.updates:
            if timing.due(k):
                where[:] = [block.name, t]
                self.gather(gathers)
                if block.name in self.input_rates:
                    block.set_input_rates(*self.input_rates[block.name].rates(t, u))
                x[:] = block.update(t, x, u)
        if self.kernel is not None:
            if (failure := self.kernel.step(k, t, h, t_next)) is not None:
                where[:] = failure[:2]
                raise ModelError(failure[2])
        elif self.events is not None:
            self.events.advance(t, t_next)
        else:
            self.substep(t, h, outputs_ready=True)
        for block, x in self.completions:
            where[:] = [block.name, t + h]
            reset = block.on_step_completed(t + h, x)
            if reset is not None:
                x[:] = reset

    def _loop_info(self) -> list[dict]:
        """Each solved loop's tear and its Newton statistics, at t_k and at the stages together."""
        def tears(plan) -> list[str]:
            return [f"{b}.{p}" + ("" if i is None else f"[{i}]") for b, p, i in plan.tears]

        return loop_statistics([(plan.index, plan.text, tears(plan), solver) for plans, solvers in
                                ((self.plan.loops, self.loops), (self.plan.stage_loops, self.stage_loops))
                                for plan, solver in zip(plans, solvers)])

    def _blocks_outside_kernel(self) -> list[tuple[str, Block]]:
        inside = self.kernel.names if self.kernel is not None else set()
        return [(name, block) for name, block in self.diagram.blocks.items() if name not in inside]

    _snapshot = master_snapshot  # the run's state at a point, and back to it (cosim.engines.master_state)
    _restore = master_restore

    def stage_outputs(self, t: float) -> None:
        """The outputs of the blocks evaluated at stages, at t from the state X."""
        self.Xs[:] = self.X
        self._outputs_at(t)

    def substep(self, t: float, dt: float, outputs_ready: bool = False) -> None:
        """One step of the plan's Runge-Kutta method of X from t over dt: stage 0 from the
        outputs at (t, X) (evaluated here unless ``outputs_ready``), then the stages 1..., each
        re-evaluating the stage outputs, then X advanced. ``where`` names the block and time
        being evaluated (for a stop's message)."""
        X, Xs, K = self.X, self.Xs, self.K
        if not outputs_ready:
            self.stage_outputs(t)
        self._derivatives_at(t, 0)
        for stage in self.plan.stages[1:]:
            Xs[:] = X
            for j, aij in stage.increments:
                Xs += (dt * aij) * K[j]
            ti = t + stage.c * dt
            self._outputs_at(ti)
            self._derivatives_at(ti, stage.index)
        for bi, ki in zip(self.plan.weights, K):
            X += (dt * bi) * ki

    def _outputs_at(self, t: float) -> None:
        """The stage blocks' outputs at t from the stage state Xs, the loops among them solved."""
        S, where = self.S, self.where
        where[1] = t
        for e in self.stage_program:
            if type(e) is not _Eval:
                e.solve(S, t)
                continue
            where[0] = e.name
            for buffer, pos, idx in e.gathers:
                buffer[pos] = S[idx]
            for view, value in zip(e.y, e.block.outputs(t, e.x, e.u)):
                view[:] = value

    def _derivatives_at(self, t: float, stage: int) -> None:
        """The continuous blocks' derivatives at t from Xs, into K[stage]."""
        S, where = self.S, self.where
        where[1] = t
        for block, x, u, gathers, dxs in self.derivs:
            where[0] = block.name
            for buffer, pos, idx in gathers:
                buffer[pos] = S[idx]
            dxs[stage][:] = block.derivatives(t, x, u)

    def stop_blocks(self) -> None:
        """Stop blocks left started by ``run(keep_started=True)``."""
        for block in reversed(getattr(self, "started_blocks", [])):
            block.stop()
        self.started_blocks = []

    def gather(self, gathers) -> None:
        """Fill input buffers from the signal vector (the gathers of ``_inputs``)."""
        for buffer, pos, idx in gathers:
            buffer[pos] = self.S[idx]

    def _finite(self) -> bool:  # the sums above can overflow where every value is finite
        return bool(np.isfinite(self.S).all() and np.isfinite(self.X).all() and np.isfinite(self.D).all())

    def _where_not_finite(self, t: float) -> str:
        return where_not_finite(self.signals, self.S, [(self.state_names, self.X),
                                                      (self.discrete_state_names, self.D)], t)

