"""The fixed-step co-simulation master.

Semantics (README "How the master steps"): communication points t_k = k h. At each t_k

1. outputs are evaluated in feedthrough order: continuous and fixed-in-minor-step blocks
   always, discrete blocks at their hits (held otherwise), constant blocks once before the run;
2. the signals are recorded;
3. discrete blocks at a hit update their state from the inputs just computed;
4. the states of all continuous blocks, stacked into one vector, are advanced together from t_k
   to t_k + h by one step of the chosen Runge-Kutta method. At every stage the continuous blocks'
   outputs are re-evaluated; discrete and fixed-in-minor-step outputs stay held.

Build time does all the planning (signal layout, views, order); the loop in ``run`` only calls
block equations on pre-allocated arrays, so it can be swapped for a compiled one.
"""

from __future__ import annotations

import math
import sys
import time as clock
from dataclasses import dataclass

import numpy as np

from blocks.base import Block, ModelError
from cosim.diagram import Diagram, Simulation
from cosim.layout import signal_layout
from cosim.result import Result
from cosim.solvers import SOLVER_TABLEAUS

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
    minor: bool  # also evaluated at the solver's stages


class _Stop(Exception):
    def __init__(self, status: str, message: str) -> None:
        self.status = status
        self.message = message


class Master:
    """Plans a diagram once, then runs it with ``run()``."""

    def __init__(self, diagram: Diagram, simulation: Simulation, kernel=None) -> None:
        """``kernel``: a ``cosim.compiled.CompiledModel`` built with ``hybrid=True``; the
        continuous blocks then run in it (outputs at t_k and whole RK steps), in place on this
        master's signal vector and state, and the master steps only the other blocks."""
        self.diagram = diagram
        self.sim = simulation
        self.tableau = SOLVER_TABLEAUS[simulation.solver]
        self.h = float(simulation.step)
        self.steps = int(round(simulation.t_end / self.h))
        self._plan()
        self.kernel = None
        if kernel is not None:
            from cosim.compiled import Kernel

            self.kernel = Kernel(kernel, diagram, self.S, self.X)
            inside = self.kernel.names
            self.evals = [e for e in self.evals if e.name not in inside]
            self.minor_evals = [e for e in self.minor_evals if e.name not in inside]
            self.derivs = [d for d in self.derivs if d[0].name not in inside]
            self.completions = [c for c in self.completions if c[0].name not in inside]

    # -- planning --------------------------------------------------------------------------------
    def _plan(self) -> None:
        d = self.diagram
        blocks = [(name, d.blocks[name]) for name in d.order]
        shared = signal_layout(d)
        layout, sources = shared.signals, shared.slots
        self.layout = layout
        self.S = np.zeros(shared.size)
        self.input_slots = sources  # input element -> signal index

        self.X = np.zeros(sum(st.size for _, b in blocks if b.sample_time.kind == "continuous" for st in b.states()))
        self.Xs = self.X.copy()
        self.K = [np.zeros_like(self.X) for _ in self.tableau.b]
        self.discrete_states: list[np.ndarray] = []
        self.state_names: list[tuple[str, str]] = []
        evals, derivs, updates, starts, completions = [], [], [], [], []
        offset = 0
        for name, block in blocks:
            inputs, gathers = [], []
            for port in block.input_ports():
                slots = sources[(name, port.name)]
                first = slots[0]
                if first is not None and slots == list(range(first, first + port.size)):
                    inputs.append(self.S[first:first + port.size])
                    continue
                buffer = np.broadcast_to(np.asarray(port.default if port.default is not None else 0.0,
                                                    dtype=float), (port.size,)).copy()
                pos = np.array([i for i, s in enumerate(slots) if s is not None], dtype=np.intp)
                idx = np.array([s for s in slots if s is not None], dtype=np.intp)
                if pos.size:
                    gathers.append((buffer, pos, idx))
                inputs.append(buffer)
            outputs = tuple(self.S[a:a + s] for a, s in (layout[(name, p.name)] for p in block.output_ports()))
            x0 = np.zeros(sum(st.size for st in block.states()))
            kind = block.sample_time.kind
            if kind == "continuous":
                x = self.Xs[offset:offset + x0.size]
                starts.append((block, self.X[offset:offset + x0.size]))
                if x0.size:
                    derivs.append((block, x, tuple(inputs), tuple(gathers),
                                   [k[offset:offset + x0.size] for k in self.K]))
                if type(block).on_step_completed is not Block.on_step_completed:
                    completions.append((block, self.X[offset:offset + x0.size]))
                self.state_names += [(name, s) for s in block.state_names()]
                offset += x0.size
                every = 1
            else:
                x = x0.copy()
                starts.append((block, x))
                every = {"fixed_in_minor_step": 1, "constant": 0}.get(kind)
                if kind == "discrete":
                    every = int(round(block.sample_time.period / self.h))
                if every and (x.size or type(block).update is not Block.update):
                    updates.append((block, x, tuple(inputs), tuple(gathers), every))
                    self.discrete_states.append(x)
            evals.append(_Eval(name, block, x, tuple(inputs), outputs, tuple(gathers), every,
                               kind == "continuous"))
        self.evals = evals
        self.constant_evals = [e for e in evals if e.every == 0]
        self.minor_evals = [e for e in evals if e.minor]
        self.derivs = derivs
        self.updates = updates
        self.starts = starts  # (block, where its initial state goes)
        self.completions = completions

        columns, self.signal_infos = shared.recorded(d)
        self.record_index = np.array(columns, dtype=np.intp)

    # -- running ---------------------------------------------------------------------------------
    def run(self, progress: bool = False, keep_started: bool = False) -> Result:
        """Simulate; always returns a Result, with status and message when it stopped early.

        ``keep_started`` leaves the blocks started (FMU instances alive) at the final state, for
        analysis at that point (``cosim.linearize``); call ``stop_blocks()`` afterwards."""
        S, X, Xs, K, h = self.S, self.X, self.Xs, self.K, self.h
        a, b, c = self.tableau.a, self.tableau.b, self.tableau.c
        decimate = max(1, int(self.sim.record_every))
        n_rows = self.steps // decimate + 1 + (1 if self.steps % decimate else 0)
        rows = np.zeros((n_rows, self.record_index.size))
        times = np.zeros(n_rows)
        row = 0
        ridx = self.record_index
        evals, minor, derivs, updates = self.evals, self.minor_evals, self.derivs, self.updates
        completions, kernel = self.completions, self.kernel
        status, message, error = "completed", "", None
        bar = _progress_bar(self.steps, progress)
        chunk = max(1, self.steps // 200)
        current, now = "?", 0.0
        done = 0
        started = clock.perf_counter()
        k = 0
        started_blocks: list[Block] = []
        errstate = np.errstate(over="ignore", invalid="ignore", divide="ignore")  # divergence is checked
        errstate.__enter__()
        try:
            for block, x0 in self.starts:
                current = block.name
                block.start(h)
                started_blocks.append(block)
                x0[:] = block.initial_state()
            Xs[:] = X
            for e in self.constant_evals:
                current = e.name
                self._gather(e.gathers)
                for view, value in zip(e.y, e.block.outputs(0.0, e.x, e.u)):
                    view[:] = value
            for k in range(self.steps + 1):
                t = now = k * h
                Xs[:] = X
                for e in evals:
                    if e.every == 1 or (e.every and k % e.every == 0):
                        current = e.name
                        for buffer, pos, idx in e.gathers:
                            buffer[pos] = S[idx]
                        for view, value in zip(e.y, e.block.outputs(t, e.x, e.u)):
                            view[:] = value
                if kernel is not None and (failure := kernel.outputs(t)) is not None:
                    current, now, text = failure
                    raise ModelError(text)
                if not math.isfinite(S.sum() + X.sum()) and not self._finite():
                    raise _Stop("diverged", self._where_not_finite(t))
                if k % decimate == 0 or k == self.steps:
                    np.take(S, ridx, out=rows[row])
                    times[row] = t
                    row += 1
                done = row
                if k == self.steps:
                    break
                for block, x, u, gathers, every in updates:
                    if k % every == 0:
                        current = block.name
                        self._gather(gathers)
                        x[:] = block.update(t, x, u)
                if kernel is not None:
                    if (failure := kernel.step(t, h)) is not None:
                        current, now, text = failure
                        raise ModelError(text)
                for i in range(len(b) if kernel is None else 0):
                    if i:
                        Xs[:] = X
                        for j, aij in enumerate(a[i]):
                            if aij:
                                Xs += (h * aij) * K[j]
                        ti = now = t + c[i] * h
                        for e in minor:
                            current = e.name
                            for buffer, pos, idx in e.gathers:
                                buffer[pos] = S[idx]
                            for view, value in zip(e.y, e.block.outputs(ti, e.x, e.u)):
                                view[:] = value
                    else:
                        ti = now = t
                    for block, x, u, gathers, dxs in derivs:
                        current = block.name
                        for buffer, pos, idx in gathers:
                            buffer[pos] = S[idx]
                        dxs[i][:] = block.derivatives(ti, x, u)
                for bi, ki in zip(b, K):
                    X += (h * bi) * ki
                if completions:
                    now = t + h
                    for block, x in completions:
                        current = block.name
                        reset = block.on_step_completed(now, x)
                        if reset is not None:
                            x[:] = reset
                if bar is not None and k % chunk == 0:
                    bar.update(k + 1 - bar.n)
        except _Stop as stop:
            status, message = stop.status, stop.message
        except KeyboardInterrupt:
            status, message = "interrupted", f"interrupted at t = {now:.6g} s"
        except ModelError as exc:
            status, message, error = "failed", f"block '{current}' at t = {now:.6g} s: {exc}", exc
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
            for block in reversed(to_stop):
                try:
                    block.stop()
                except Exception as exc:  # a failing clean-up must not hide the run's outcome
                    if status == "completed":
                        status, message, error = "failed", f"block '{block.name}' failed to stop: {exc}", exc
            if bar is not None:
                bar.update((bar.total if status == "completed" else k) - bar.n)
                bar.close()
        wall = clock.perf_counter() - started
        return Result(times[:done], rows[:done], self.signal_infos, status=status, message=message,
                      wall_time=wall, error=error)

    def stop_blocks(self) -> None:
        """Stop blocks left started by ``run(keep_started=True)``."""
        for block in reversed(getattr(self, "started_blocks", [])):
            block.stop()
        self.started_blocks = []

    def _gather(self, gathers) -> None:
        for buffer, pos, idx in gathers:
            buffer[pos] = self.S[idx]

    def _finite(self) -> bool:
        return bool(np.isfinite(self.S).all() and np.isfinite(self.X).all()
                    and all(np.isfinite(x).all() for x in self.discrete_states))

    def _where_not_finite(self, t: float) -> str:
        for (block, port), (start, size) in self.layout.items():
            bad = np.flatnonzero(~np.isfinite(self.S[start:start + size]))
            if bad.size:
                element = "" if size == 1 else f"[{bad[0]}]"
                return f"signal {block}.{port}{element} is {self.S[start + bad[0]]} at t = {t:.6g} s"
        bad = np.flatnonzero(~np.isfinite(self.X))
        if bad.size:
            block, state = self.state_names[bad[0]]
            return f"state {block}.{state} is {self.X[bad[0]]} at t = {t:.6g} s"
        return f"a discrete state is not finite at t = {t:.6g} s"


def _progress_bar(total: int, wanted: bool):
    """A tqdm bar on a terminal, shown only once the run has taken more than a second."""
    if not wanted or not sys.stderr.isatty():
        return None
    from tqdm import tqdm

    return tqdm(total=total + 1, delay=1.0, unit="step", file=sys.stderr, leave=False)
