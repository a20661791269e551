"""The Python engine: the compiled engine's loop generated as Python instead of C, for machines
without a C compiler and for reading.

One function runs the whole diagram: every signal, state, stage value and parameter is a local
float, every block's cse'd expressions are inlined (printed as ``SymbolicBlock`` lambdifies
them), the Runge-Kutta stages are unrolled from the master's tableau. Same semantics and same
rounding as ``Master.run`` and the C loop: results are bit-identical. The source is cached on
disk beside the C library (``cosim_<structure key>.py``); a second load compiles it without
sympy. It is our own text from our own block equations; no user input is ever part of it
other than as float literals.
"""

from __future__ import annotations

import math
import operator
from pathlib import Path

from blocks.symbolic import MATH
from cosim.compiled import _GENERATOR, GeneratedModel
from cosim.diagram import Diagram
from cosim.solvers import SOLVER_TABLEAUS

__all__ = ["PythonModel"]


class PythonModel(GeneratedModel):
    """A diagram's structure as one generated Python function."""

    engine = "python"
    suffix = ".py"

    def _generate(self, diagram: Diagram) -> tuple[str, dict]:
        from cosim.lowering import NamedPythonPrinter, lower, print_assignments

        lowered = lower(diagram)
        n_s, n_x, n_g = lowered.layout.size, lowered.n_x, len(lowered.guards)
        tableau = SOLVER_TABLEAUS[diagram.simulation.solver]

        def spell(ref: tuple, stage: int) -> str:
            kind = ref[0]
            if kind == "t":
                return "t" if stage == 0 else "ti"
            if kind == "x":
                return f"{'x' if stage == 0 else 'xs'}{ref[1]}"
            if kind == "c":
                if not math.isfinite(ref[1]):
                    raise ValueError(f"an unconnected input's default is {ref[1]}")
                return f"({ref[1]!r})"
            return f"{kind}{ref[1]}"

        def block_code(stage: int, what: str, indent: str) -> list[str]:
            lines = []
            for lb in lowered.blocks:
                render = {symbol: spell(ref, stage) for symbol, ref in lb.refs.items()}
                if what == "outputs":
                    lines += print_assignments(lb.outputs, NamedPythonPrinter, render, f"_b{lb.index}o{{}}",
                                               "{} = {}", "{} = {}", "S{}")
                    lines += print_assignments(lb.guards, NamedPythonPrinter, render, f"_b{lb.index}g{{}}",
                                               "{} = {}", "{} = {}", "g{}")
                else:
                    lines += print_assignments(lb.derivatives, NamedPythonPrinter, render, f"_b{lb.index}d{{}}",
                                               "{} = {}", "{} = {}", f"k{stage}_{{}}")
            return [indent + line for line in lines]

        def names(prefix: str, n: int) -> list[str]:
            return [f"{prefix}{i}" for i in range(n)]

        def tuple_of(items: list[str]) -> str:
            return "(" + "".join(f"{item}, " for item in items) + ")"

        signals, guards = names("S", n_s), names("g", n_g)

        def checks(stage: int, indent: str) -> list[str]:
            """The guards (first failing: stop, keeping signals, state and guards) after outputs."""
            time, state = ("t", names("x", n_x)) if stage == 0 else ("ti", names("xs", n_x))
            kept = tuple_of(signals + state + guards)
            return [f"{indent}if not g{k} >= 0.0:\n{indent}    return row, {k}, {time}, {kept}, ''"
                    for k in range(n_g)]

        body = ["def cosim_run(x_in, p_in, steps, h, every, pick, rows):",
                f"    {tuple_of(names('x', n_x))} = x_in" if n_x else "    pass",
                f"    {tuple_of(names('p', len(lowered.parameters)))} = p_in" if lowered.parameters else "",
                *(f"    {v} = 0.0" for v in signals + guards),
                "    row = 0",
                "    t = 0.0",
                "    try:",
                "        for n in range(steps + 1):",
                "            t = n * h"]
        body += block_code(0, "outputs", "            ")
        body += checks(0, "            ")
        every_value = " + ".join(signals + names("x", n_x)) or "0.0"
        body += [f"            if not isfinite({every_value}) and not all(map(isfinite, "
                 f"{tuple_of(signals + names('x', n_x))})):",
                 "                return row, -1, t, None, ''",
                 "            if n % every == 0 or n == steps:",
                 f"                if pick is not None: rows[row] = pick({tuple_of(signals)})",
                 "                row += 1",
                 "            if n == steps:",
                 "                break"]
        for i in range(len(tableau.b)):
            if i:
                for j in range(n_x):
                    increments = "".join(f" + (h * {tableau.a[i][m]!r}) * k{m}_{j}" for m in range(i)
                                         if tableau.a[i][m])
                    body.append(f"            xs{j} = x{j}{increments}")
                body.append(f"            ti = t + {tableau.c[i]!r} * h")
                body += block_code(i, "outputs", "            ")
                body += checks(i, "            ")
            body += block_code(i, "derivatives", "            ")
        for j in range(n_x):
            body.append(f"            x{j} = x{j}" + "".join(f" + (h * {b!r}) * k{i}_{j}"
                                                         for i, b in enumerate(tableau.b)))
        body += ["    except KeyboardInterrupt:",
                 "        return row, -1, t, None, 'interrupted'",
                 "    except (OverflowError, ZeroDivisionError, ValueError) as exc:",
                 "        return row, -1, t, None, f'{type(exc).__name__} ({exc}) at t = {t:.6g} s'",
                 "    return row, -1, t, None, ''"]
        source = f"# diagram {diagram.name!r}: generated by {_GENERATOR} (Python); {tableau.name}\n" \
            + "\n".join(line for line in body if line) + "\n"
        layout = {"generator": _GENERATOR, "n_x": n_x, "n_y": n_s, "parameters": lowered.parameters,
                  "guards": lowered.guards}
        return source, layout

    def _build(self, source: str, artefact: Path, temporary: Path) -> None:
        temporary.write_text(source)

    def _load(self, artefact: Path) -> None:
        namespace = {**vars(math), **MATH}  # what lambdify's namespace has: math, then sign
        exec(compile(artefact.read_text(), str(artefact), "exec"), namespace)  # noqa: S102 - our generated code
        self._run = namespace["cosim_run"]

    def _execute(self, x, p, steps, h, every, record, rows, kept, slaves):
        assert slaves is None, "the python engine has no hybrid mode"
        pick = operator.itemgetter(*record.tolist()) if record.size else None
        done, failure, t_stop, values, stopped = self._run(x.tolist(), p.tolist(), steps, h, every, pick, rows)
        if values is not None:
            kept[:len(values)] = values
        if stopped == "interrupted":
            return done, failure, t_stop, "interrupted", ""
        return done, failure, t_stop, "diverged" if stopped else None, stopped
