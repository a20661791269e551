"""The Python engine for diagrams with located events or algebraic loops: the step's pieces
generated as Python functions over arrays (outputs at a point, stage outputs, derivatives,
updates, each event block's indicators, mode updates and resets, and each loop step's block
outputs and dy/du), run by ``EventStepper`` with the interpreted engine's own ``EventLocator``
and ``LoopSolver``, so that the events, the event iteration, the loops and the numbers are the
interpreted engine's. (Without either the engine inlines the whole loop: ``python``.)
"""

from __future__ import annotations

import math

import numpy as np

from blocks.base import ModelError
from cosim.engines.codegen.lowering import Lowered, LoweredBlock, always
from cosim.engines.codegen.model import DIVERGED, EventState, Outcome, Values
from cosim.engines.codegen.python_blocks import PythonBlockLines
from cosim.engines.events import EventLocator
from cosim.engines.loops import LoopSolver, LoopStep, loop_statistics
from cosim.engines.step import StepPlan, failed_message

__all__ = ["EventStepper", "event_module"]


_LINES = PythonBlockLines(arrays=True)


def _assign(lb: LoweredBlock, what, temporary: str, target: str) -> list[str]:
    return _LINES.assign(lb, what, 0, temporary, target)


def _function(name: str, arguments: str, body: list[str]) -> list[str]:
    return [f"def {name}({arguments}):", *(f"    {line}" for line in body or ["pass"]), ""]


def _sequence(lowered: Lowered, sequence, loops, held: list[str], at_point: bool) -> list[str]:
    """The evaluations of ``sequence`` (held blocks at their hits at a point), each loop's span a
    call of the stepper's solver (``_loop``, given in the namespace)."""
    blocks = {lb.name: lb for lb in lowered.blocks}
    spans = {loop.span[0]: (k, loop) for k, loop in enumerate(lowered.loops) if loop in loops}
    body, i = [], 0
    while i < len(sequence):
        if i in spans:
            k, loop = spans[i]
            body.append(f"_loop({k}, t, x)")
            i = loop.span[1]
            continue
        timing = sequence[i]
        i += 1
        lb = blocks.get(timing.name)
        if lb is None or not timing.every:
            continue
        if always(timing) or not at_point:
            body += _LINES.outputs(lb, 0)
        else:
            body += [f"if n % ev[{held.index(timing.name if timing.after is None else timing.after)}] == 0:",
                     *(f"    {line}" for line in _LINES.outputs(lb, 0) or ["pass"])]
    return body


def event_module(lowered: Lowered, held: list[str]) -> list[str]:
    """The lines of the generated module."""
    plan, blocks = lowered.plan, {lb.name: lb for lb in lowered.blocks}
    args = "t, x, d, m, p, r, S"
    lines = _function("constants", args + ", g", [line for t in plan.constants if t.name in blocks
                                                  for line in _LINES.outputs(blocks[t.name], 0)])
    at_k = [loop for loop in lowered.loops if not loop.stage]
    at_stages = [loop for loop in lowered.loops if loop.stage]
    lines += _function("outputs", "n, " + args + ", g, ev", _sequence(lowered, plan.outputs, at_k, held, True))
    lines += _function("stage_outputs", args + ", g", _sequence(lowered, plan.minor, at_stages, held, False))
    lines += _function("derivatives", args + ", dx",
                       [line for lb in lowered.blocks if lb.timing.continuous and lb.derivatives.reduced
                        for line in _assign(lb, lb.derivatives, f"_b{lb.index}d{{}}", "dx[{}]")])
    body = []
    for timing in plan.updates:
        lb = blocks.get(timing.name)
        if lb is not None and lb.has_update:
            body += [f"if n % ev[{held.index(lb.name)}] == 0:",
                     *(f"    {line}" for line in _LINES.update(lb) or ["pass"])]
    lines += _function("updates", "n, " + args + ", ev", body)
    for lb in lowered.event_blocks():
        ev, i = lb.events, lb.index
        z = _assign(lb, ev.indicators, f"_z{i}_{{}}", "z[{}]")
        lines += _function(f"indicators_{i}", args, [f"z = [0.0] * {lowered.n_z}", *z,
                                                     f"return z[{ev.first_indicator}:"
                                                     f"{ev.first_indicator + len(ev.indicators.reduced)}]"])
        lines += _function(f"modes_{i}", args, [f"mn = [0.0] * {ev.n_modes}",
                                                *_assign(lb, ev.modes, f"_m{i}_{{}}", "mn[{}]"), "return mn"])
        if ev.resets is not None:
            lines += _function(f"resets_{i}", args, [f"xn = [0.0] * {lb.n_states}",
                                                     *_assign(lb, ev.resets, f"_x{i}_{{}}", "xn[{}]"), "return xn"])
    for k, loop in enumerate(lowered.loops):  # each span step: its block's outputs, its dy/du
        for s, step in enumerate(loop.steps):
            lb = lowered.blocks[step.block]
            lines += _function(f"loop{k}_run{s}", args + ", g", _LINES.outputs(lb, 0))
            lines += _function(f"loop{k}_jacobian{s}", args, [f"J = [0.0] * {len(step.inputs) * len(step.outputs)}",
                                                              *_assign(lb, step.jacobian, f"_j{k}_{{}}", "J[{}]"),
                                                              "return J"])
            if step.opens is not None:  # whether its outputs do not depend on the torn values now
                lines += _function(f"loop{k}_open{s}", args, [f"O = [0.0] * {len(step.opens.reduced)}",
                                                              *_assign(lb, step.opens, f"_o{k}_{{}}", "O[{}]"),
                                                              "return all(v == 1 for v in O)"])
    return lines


class _GuardFailed(Exception):
    def __init__(self, index: int, t: float, x: list) -> None:
        self.index, self.t, self.x = index, t, list(x)


class _View:
    """A block's part of a list, as the locator handles a block's state view."""

    def __init__(self, values: list, start: int, n: int) -> None:
        self.values, self.start, self.n = values, start, n

    def copy(self) -> list:
        return self.values[self.start:self.start + self.n]

    def __setitem__(self, key, new) -> None:
        self.values[self.start:self.start + self.n] = [float(v) for v in new]


class _EventBlock:
    """An event block of the generated module, as the locator calls a block."""

    event_pending = False  # (its passes are the locator's: it never needs one of its own)

    def __init__(self, stepper: EventStepper, index: int, modes: np.ndarray, namespace: dict) -> None:
        self.stepper, self.modes, self.modes_changed = stepper, modes, False
        self._indicators, self._modes = namespace[f"indicators_{index}"], namespace[f"modes_{index}"]
        self._resets = namespace.get(f"resets_{index}")

    def _arguments(self, t: float) -> tuple:
        s = self.stepper
        return t, s.X, s.D, s.M.tolist(), s.P, s.R, s.S

    def event_indicators(self, t, x, u) -> np.ndarray:
        return np.array(self._indicators(*self._arguments(t)), dtype=float)

    def on_event(self, t, x, u):
        """As ``SymbolicBlock.on_event``."""
        new = np.array(self._modes(*self._arguments(t)), dtype=float)
        self.modes_changed = False
        if not np.array_equal(new, self.modes):
            self.modes_changed = True
            self.modes[:] = new
        if self._resets is None:
            return None
        reset = np.array(self._resets(*self._arguments(t)), dtype=float)
        return None if np.array_equal(reset, x.copy()) else reset

    @staticmethod
    def next_event_time() -> float:
        return math.inf


class EventStepper:
    """The interpreted master's loop over the generated functions (``event_module``), with its
    ``EventLocator`` where the diagram has events and its ``LoopSolver`` per loop (this object
    gives the locator ``X``, ``S``, ``substep``, ``stage_outputs``, ``gather`` and ``where``)."""

    def __init__(self, namespace: dict, manifest: dict, plan: StepPlan, values: Values, events: EventState,
                 tolerance: float, S: np.ndarray) -> None:
        self.f, self.plan = namespace, plan
        self.X, self.D, self.P, self.R = (values.x.tolist(), values.d.tolist(), values.p.tolist(),
                                          values.r.tolist())
        self.M, self.EV = events.m, values.every.tolist()
        self.values, self.signals = values, S  # written back where the run completes (a snapshot)
        self.S, self.G = S.tolist(), [0.0] * len(manifest["guards"])
        self.K = [[0.0] * len(self.X) for _ in plan.weights]
        self.where = ["?", 0.0]
        self.n, self._at = 0, (0.0, self.X)  # the point being evaluated; (t, x) a loop is solved at
        located = []
        for b in manifest["event_blocks"]:
            block = _EventBlock(self, b["index"], self.M[b["first_mode"]:b["first_mode"] + b["n_modes"]], namespace)
            located.append((b["name"], block, None, _View(self.X, b["first_state"], b["n_states"]), (), ()))
        held = np.array(manifest.get("held_signals", []), dtype=np.intp)
        self.locator = EventLocator(self, located, tolerance, held) if located else None
        self.loops = [self._solver(k, loop, events) for k, loop in enumerate(manifest.get("loops", []))]
        self.manifest_loops = manifest.get("loops", [])
        namespace["_loop"] = self._loop
        if values.extra is not None and self.locator is not None:  # going on from a snapshot
            self.locator.restore(values.extra["events"])

    def _solver(self, k: int, loop: dict, events: EventState) -> LoopSolver:
        f, steps = self.f, []
        for s, step in enumerate(loop["steps"]):
            run, jacobian = f[f"loop{k}_run{s}"], f[f"loop{k}_jacobian{s}"]
            held, opens = step["held"], f.get(f"loop{k}_open{s}")
            steps.append(LoopStep(
                step["block"], lambda run=run: run(*self._at, self.D, self.M.tolist(), self.P, self.R, self.S, self.G),
                step["inputs"], step["outputs"],
                lambda jacobian=jacobian: jacobian(*self._at, self.D, self.M.tolist(), self.P, self.R, self.S),
                (lambda: True) if held is None else (lambda held=held: self.n % self.EV[held] == 0),
                (lambda: False) if opens is None else
                (lambda opens=opens: opens(*self._at, self.D, self.M.tolist(), self.P, self.R, self.S))))
        tolerance, max_iterations = events.loop_settings
        return LoopSolver(loop["text"], loop["slots"], steps, tolerance, max_iterations)

    def _loop(self, k: int, t: float, x: list) -> None:
        """The generated evaluations' call: loop k solved at (t, x)."""
        self._at = (t, x)
        self.where[:] = [self.loops[k].steps[-1].block, t]
        self.loops[k].solve(self.S, t)

    def loop_info(self) -> list[dict]:
        """As the interpreted engine reports its loops (a loop's t_k and stage solves together)."""
        return loop_statistics([(loop["index"], loop["text"], loop["tears"], solver)
                                for loop, solver in zip(self.manifest_loops, self.loops)])

    def gather(self, gathers) -> None:  # the generated functions read the signals themselves
        pass

    def _check(self, t: float, x: list) -> None:
        for index, value in enumerate(self.G):
            if not value >= 0.0:
                raise _GuardFailed(index, t, x)

    def stage_outputs(self, t: float, x: list | None = None) -> None:
        x = self.X if x is None else x
        self.where[1] = t
        self.f["stage_outputs"](t, x, self.D, self.M.tolist(), self.P, self.R, self.S, self.G)
        self._check(t, x)

    def substep(self, t: float, dt: float, outputs_ready: bool = False) -> None:
        """As ``Master.substep``: the stages' increments added one by one, in the tableau's order."""
        X, K, m, derivatives = self.X, self.K, self.M.tolist(), self.f["derivatives"]
        if not outputs_ready:
            self.stage_outputs(t)
        derivatives(t, X, self.D, m, self.P, self.R, self.S, K[0])
        for stage in self.plan.stages[1:]:
            xs = list(X)
            for j, a in stage.increments:
                step, k = dt * a, K[j]
                xs = [v + step * kv for v, kv in zip(xs, k)]
            ti = t + stage.c * dt
            self.stage_outputs(ti, xs)
            derivatives(ti, xs, self.D, m, self.P, self.R, self.S, K[stage.index])
        for b, k in zip(self.plan.weights, K):
            step = dt * b
            X[:] = [v + step * kv for v, kv in zip(X, k)]

    def run(self, steps: int, h: float, record_every: int, record: np.ndarray, rows: np.ndarray,
            kept: np.ndarray, first: int = 0) -> Outcome:
        with np.errstate(over="ignore", invalid="ignore", divide="ignore"):  # divergence is checked
            return self._run(steps, h, record_every, record.tolist(), rows, kept, first)

    def _run(self, steps: int, h: float, record_every: int, picks: list, rows: np.ndarray, kept: np.ndarray,
             first: int) -> Outcome:
        f, X, D, P, R, S, G = self.f, self.X, self.D, self.P, self.R, self.S, self.G
        row, t = 0, 0.0
        try:
            f["constants"](0.0, X, D, self.M.tolist(), P, R, S, G)
            self._check(0.0, X)
            for n in range(first, steps + 1):
                t = n * h
                f["outputs"](n, t, X, D, self.M.tolist(), P, R, S, G, self.EV)
                self._check(t, X)
                self.n = n
                if n == 0 and self.locator is not None and self.locator.initialize(t):
                    f["outputs"](n, t, X, D, self.M.tolist(), P, R, S, G, self.EV)
                    self._check(t, X)
                if not all(map(math.isfinite, S + X + D)):
                    kept[:len(S) + len(X) + len(D)] = S + X + D
                    return self._outcome(row, DIVERGED, t)
                if n % record_every == 0 or n == steps:
                    rows[row] = [S[i] for i in picks]
                    row += 1
                if n == steps:
                    break
                f["updates"](n, t, X, D, self.M.tolist(), P, R, S, self.EV)
                if self.locator is not None:
                    self.locator.advance(t, (n + 1) * h)
                else:
                    self.substep(t, h, outputs_ready=True)
        except _GuardFailed as failed:
            kept[:len(S) + len(X) + len(D) + len(G)] = S + failed.x + D + G
            return self._outcome(row, failed.index, failed.t)
        except ModelError as exc:
            return self._outcome(row, -1, self.where[1], "failed", failed_message(self.where[0], self.where[1],
                                                                                  str(exc)))
        except KeyboardInterrupt:
            return self._outcome(row, -1, t, "interrupted")
        except (OverflowError, ZeroDivisionError, ValueError) as exc:
            return self._outcome(row, -1, t, "diverged", f"{type(exc).__name__} ({exc}) at t = {t:.6g} s")
        values = self.values
        values.x[:], values.d[:], values.r[:], self.signals[:] = X, D, R, S
        outcome = self._outcome(row, -1, t)
        outcome.extra = {"events": self.locator.state()} if self.locator is not None else {}
        return outcome

    def _outcome(self, row: int, failure: int, t: float, status: str | None = None, message: str = "") -> Outcome:
        events = None if self.locator is None else (len(self.locator.times), list(self.locator.log))
        return Outcome(row, failure, t, status, message, events=events, loops=self.loop_info() or None)
