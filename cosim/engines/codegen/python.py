"""The Python engine: the step of ``cosim.engines.step`` generated as one Python function over
the lowered block equations, for machines without a C compiler and for reading.

Every signal, state, stage value and parameter is a local float, every block's cse'd
expressions are inlined (printed as ``SymbolicBlock`` lambdifies them), the Runge-Kutta stages
are unrolled from the tableau. Same semantics and same rounding as the interpreted engine and
the C loop: results are bit-identical. The source is cached on disk beside the C library
(``cosim_<structure key>.py``); a second load compiles it without sympy. It is our own text
from our own block equations; no user input is ever part of it other than as float literals.
"""

from __future__ import annotations

import math
import operator
from pathlib import Path

import numpy as np

from blocks.symbolic import MATH
from cosim.core.diagram import BlockDiagram
from cosim.engines.codegen.lowering import Lowered, LoweredBlock, lower
from cosim.engines.codegen.model import DIVERGED, GENERATOR, EventState, GeneratedModel, Outcome, Values
from cosim.engines.codegen.python_blocks import PythonBlockLines
from cosim.engines.codegen.python_events import EventStepper, event_module
from cosim.engines.step import plan_step

__all__ = ["PythonModel"]


def _names(prefix: str, n: int) -> list[str]:
    return [f"{prefix}{i}" for i in range(n)]


def _tuple(items: list[str]) -> str:
    return "(" + "".join(f"{item}, " for item in items) + ")"


class _Printer:
    """The lines of one generated function, for one lowered diagram."""

    def __init__(self, lowered: Lowered, held: list[str]) -> None:
        self.lowered, self.held = lowered, held
        self.blocks = {lb.name: lb for lb in lowered.blocks}
        n_s, n_x, n_d, n_g = lowered.signals.size, lowered.n_x, lowered.n_d, len(lowered.guards)
        self.signals, self.guards = _names("S", n_s), _names("g", n_g)
        self.x, self.xs, self.d = _names("x", n_x), _names("xs", n_x), _names("d", n_d)
        self.lines = PythonBlockLines(arrays=False)

    def when(self, lb: LoweredBlock, lines: list[str], indent: str) -> list[str]:
        if lb.timing.continuous:
            return [indent + line for line in lines]
        return [f"{indent}if n % ev{self.held.index(lb.name)} == 0:"] + [f"{indent}    {line}" for line in lines] \
            + ([f"{indent}    pass"] if not lines else [])

    def checks(self, stage: int, indent: str) -> list[str]:
        """The guards (the first failing one stops the run, keeping signals, states, guards)."""
        time, state = ("t", self.x) if stage == 0 else ("ti", self.xs)
        kept = _tuple(self.signals + state + self.d + self.guards)
        return [f"{indent}if not g{k} >= 0.0:\n{indent}    return row, {k}, {time}, {kept}, ''"
                for k in range(len(self.guards))]

    def function(self) -> list[str]:
        lowered, plan, blocks = self.lowered, self.lowered.plan, self.blocks
        every_value = " + ".join(self.signals + self.x + self.d) or "0.0"
        kept = _tuple(self.signals + self.x + self.d + self.guards)
        final = _tuple(self.signals + self.x + self.d)
        body = ["def cosim_run(x_in, d_in, p_in, ev_in, steps, h, every, pick, rows, first, s_in):",
                f"    {_tuple(self.x)} = x_in" if self.x else "",
                f"    {_tuple(self.d)} = d_in" if self.d else "",
                f"    {_tuple(_names('p', len(lowered.parameters)))} = p_in" if lowered.parameters else "",
                f"    {_tuple(_names('ev', len(self.held)))} = ev_in" if self.held else "",
                *(f"    {v} = 0.0" for v in self.guards + self.xs + _names("r", lowered.n_r)),
                f"    {_tuple(self.signals)} = s_in" if self.signals else "",
                "    row = 0",
                "    t = 0.0",
                "    try:"]
        for timing in plan.constants:
            if timing.name in blocks:
                body += ["        " + line for line in self.lines.outputs(blocks[timing.name], 0)]
        body += self.checks(0, "        ")
        body += ["        for n in range(first, steps + 1):", "            t = n * h"]
        indent = "            "
        for timing in plan.outputs:  # 1. outputs
            if timing.every and timing.name in blocks:
                lb = blocks[timing.name]
                body += self.when(lb, self.lines.outputs(lb, 0), indent)
        body += self.checks(0, indent)
        body += [f"{indent}if not isfinite({every_value}) and not all(map(isfinite, "
                 f"{_tuple(self.signals + self.x + self.d)})):",
                 f"{indent}    return row, {DIVERGED}, t, {kept}, ''",
                 f"{indent}if n % every == 0 or n == steps:",  # 2. record
                 f"{indent}    if pick is not None: rows[row] = pick({_tuple(self.signals)})",
                 f"{indent}    row += 1",
                 f"{indent}if n == steps:",
                 f"{indent}    break"]
        for timing in plan.updates:  # 3. discrete updates
            lb = blocks.get(timing.name)
            if lb is not None and lb.has_update:
                body += self.when(lb, self.lines.update(lb), indent)
        continuous = [lb for lb in lowered.blocks if lb.timing.continuous]
        at_stages = [lb for lb in lowered.blocks if lb.timing.at_stages]
        for stage in plan.stages:  # 4. one Runge-Kutta step
            i = stage.index
            if i:
                for j in range(lowered.n_x):
                    increments = "".join(f" + (h * {a!r}) * k{m}_{j}" for m, a in stage.increments)
                    body.append(f"{indent}xs{j} = x{j}{increments}")
                body.append(f"{indent}ti = t + {stage.c!r} * h")
                for lb in at_stages:
                    body += [indent + line for line in self.lines.outputs(lb, i)]
                body += self.checks(i, indent)
            for lb in continuous:
                body += [indent + line for line in self.lines.assign(lb, lb.derivatives, i, f"_b{lb.index}d{{}}",
                                                              f"k{i}_{{}}")]
        for j in range(lowered.n_x):
            body.append(f"{indent}x{j} = x{j}" + "".join(f" + (h * {b!r}) * k{i}_{j}"
                                                        for i, b in enumerate(plan.weights)))
        body += ["    except KeyboardInterrupt:",
                 "        return row, -1, t, None, 'interrupted'",
                 "    except (OverflowError, ZeroDivisionError, ValueError) as exc:",
                 "        return row, -1, t, None, f'{type(exc).__name__} ({exc}) at t = {t:.6g} s'",
                 f"    return row, -1, t, {final}, 'completed'"]
        return [line for line in body if line]


class PythonModel(GeneratedModel):
    """A diagram's structure as one generated Python function."""

    engine = "python"
    suffix = ".py"

    def _generate(self, diagram: BlockDiagram) -> tuple[str, dict]:
        lowered = lower(diagram)
        events = bool(lowered.n_z or lowered.loops)  # the locator and the loops need the step's pieces as functions
        lines = event_module(lowered, lowered.held()) if events else _Printer(lowered, lowered.held()).function()
        source = f"# diagram {diagram.name!r}: generated by {GENERATOR} (Python); {lowered.plan.tableau.name}\n" \
            + "\n".join(lines) + "\n"
        return source, lowered.manifest()

    def _build(self, source: str, artefact: Path, temporary: Path) -> None:
        temporary.write_text(source)

    def _load(self, artefact: Path) -> None:
        namespace = {**vars(math), **MATH}  # what lambdify's namespace has: math, then sign
        exec(compile(artefact.read_text(), str(artefact), "exec"), namespace)  # noqa: S102 - our generated code
        self._namespace = namespace
        self._run = namespace.get("cosim_run")

    def _execute(self, values: Values, steps, h, record_every, record, rows, kept, slaves,
                 events: EventState, first: int = 0, S: np.ndarray | None = None) -> Outcome:
        if slaves is not None:
            raise ValueError("the python engine has no hybrid mode")
        S = np.zeros(max(1, self.manifest["n_y"])) if S is None else S
        if self._run is None:  # located events: the step's pieces, run by the interpreted engine's locator
            plan = plan_step(self.diagram, self.diagram.simulation)
            stepper = EventStepper(self._namespace, self.manifest, plan, values, events, events.struct.tolerance,
                                   S)
            return stepper.run(steps, h, record_every, record, rows, kept, first)
        pick = operator.itemgetter(*record.tolist()) if record.size else None
        n_y = self.manifest["n_y"]
        done, failure, t_stop, stopped_at, text = self._run(values.x.tolist(), values.d.tolist(), values.p.tolist(),
                                                            values.every.tolist(), steps, h, record_every, pick, rows,
                                                            first, S[:n_y].tolist())
        if text == "completed":  # where it ended: the signals and the states (a snapshot takes them)
            n_x = values.x.size
            S[:n_y], values.x[:], values.d[:] = stopped_at[:n_y], stopped_at[n_y:n_y + n_x], stopped_at[n_y + n_x:]
            return Outcome(done, failure, t_stop)
        if stopped_at is not None:
            kept[:len(stopped_at)] = stopped_at
        if text == "interrupted":
            return Outcome(done, failure, t_stop, "interrupted")
        return Outcome(done, failure, t_stop, "diverged" if text else None, text)
