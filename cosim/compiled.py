"""The compiled engine: a diagram whose blocks are all continuous SymbolicBlocks runs as one C
loop, generated from the same composed expressions the FMU exporter uses.

Same semantics as ``Master.run`` (fixed-step Runge-Kutta from the master's tableau, outputs at
every stage from the stage state, every output recorded at t_k = k h, a stop at the first
non-finite value). The shared library is cached on disk by the hash of its C source
(``$COSIM_CACHE`` or ``~/.cache/cosim``), so a second run of the same diagram does not compile.
Anything else (FMUs, plain Python blocks, discrete or held blocks) runs on the Python master.
"""

from __future__ import annotations

import ctypes
import hashlib
import os
import subprocess
import time as clock
from pathlib import Path

import numpy as np
import sympy as sp

from blocks.symbolic import SymbolicBlock
from cosim.diagram import Diagram, Simulation
from cosim.errors import CosimError
from cosim.result import Result, SignalInfo
from cosim.solvers import SOLVER_TABLEAUS

__all__ = ["CompiledModel", "compile_diagram", "why_not_compiled"]


def why_not_compiled(diagram: Diagram) -> str | None:
    """None when the compiled engine can run the diagram, else the reason (for run.json)."""
    for name, block in diagram.blocks.items():
        if not isinstance(block, SymbolicBlock):
            return f"block '{name}' ({type(block).__name__}) has no symbolic equations"
        if block.sample_time.kind != "continuous":
            return f"block '{name}' runs {block.sample_time}"
    if any(c.source.index is not None or c.target.index is not None for c in diagram.connections):
        return "element connections are not compiled yet"
    return None


def _cache_dir() -> Path:
    folder = Path(os.environ.get("COSIM_CACHE", Path.home() / ".cache" / "cosim"))
    folder.mkdir(parents=True, exist_ok=True)
    return folder


class CompiledModel:
    """A diagram compiled to one shared library; ``run(simulation)`` returns a Result."""

    def __init__(self, diagram: Diagram) -> None:
        from fmu.export import _compose

        reason = why_not_compiled(diagram)
        if reason:
            raise CosimError(f"cannot compile diagram '{diagram.name}': {reason}")
        self.diagram = diagram
        started = clock.perf_counter()
        composed = _compose(diagram, list(diagram.blocks))
        names = {s: sp.Symbol(f"x[{k}]") for k, (_, s, _, _) in enumerate(composed.states)}
        names.update({sym: sp.Symbol(f"p[{k}]") for k, (_, sym, *_) in enumerate(composed.parameters)})
        names.update({sym: sp.Float(value) for _, sym, _, _, value in composed.inputs})  # unconnected: defaults
        names[composed.time] = sp.Symbol("t")
        self.parameters = np.array([value for _, _, value, _, _ in composed.parameters], dtype=float)
        self.x0 = np.array([value for _, _, value, _ in composed.states], dtype=float)
        self.n_y = len(composed.outputs)
        source = self._source(composed, names)
        digest = hashlib.sha256(source.encode()).hexdigest()[:24]
        library = _cache_dir() / f"cosim_{digest}.so"
        self.cached = library.exists()
        if not self.cached:
            c_file = library.with_suffix(".c")
            c_file.write_text(source)
            temporary = library.with_suffix(f".{os.getpid()}.tmp")
            done = subprocess.run(["gcc", "-O2", "-shared", "-fPIC", "-std=c99", "-o", str(temporary), str(c_file),
                                   "-lm"], capture_output=True, text=True)
            if done.returncode != 0:
                raise CosimError(f"compiling diagram '{diagram.name}' failed:\n{done.stderr.strip()}")
            temporary.replace(library)
        self.compile_time = clock.perf_counter() - started
        self._lib = ctypes.CDLL(str(library))
        pointer = np.ctypeslib.ndpointer(dtype=np.float64, flags="C_CONTIGUOUS")
        self._lib.cosim_run.argtypes = [pointer, pointer, ctypes.c_long, ctypes.c_double, ctypes.c_long, pointer,
                                        pointer]
        self._lib.cosim_run.restype = ctypes.c_long

    def _source(self, composed, names) -> str:
        from fmu.export import c_assignments

        tableau = SOLVER_TABLEAUS[self.diagram.simulation.solver]
        n_x, n_y, stages = len(composed.states), len(composed.outputs), len(tableau.b)
        unused = "    (void)t; (void)x; (void)p;"
        derivatives = c_assignments([f"dx[{k}]" for k in range(n_x)], composed.derivatives, names, unused)
        outputs = c_assignments([f"y[{k}]" for k in range(n_y)], [e for _, e, _, _ in composed.outputs], names, unused)
        stage_code = []
        for i in range(stages):
            terms = " + ".join(f"{a!r} * k[{j}][i]" for j, a in enumerate(tableau.a[i]) if a) or "0.0"
            stage_code.append(f"        for (i = 0; i < NX; i++) xs[i] = x[i] + h * ({terms});\n"
                              f"        derivatives(t + {tableau.c[i]!r} * h, xs, p, k[{i}]);")
        update = " + ".join(f"{b!r} * k[{j}][i]" for j, b in enumerate(tableau.b))
        return f"""/* diagram {self.diagram.name}: generated by cosim.compiled; {tableau.name} */
#include <math.h>
#ifndef M_PI
#define M_PI 3.14159265358979323846
#endif
#define NX {n_x}
#define NY {n_y}
#define DIM(n) ((n) > 0 ? (n) : 1)

static void derivatives(double t, const double *x, const double *p, double *dx) {{
{derivatives}
}}

static void outputs(double t, const double *x, const double *p, double *y) {{
{outputs}
}}

/* rows: the outputs at t_k = k h for k a multiple of every, and the last; returns the rows
   written (fewer when a value became non-finite: the rows before it). */
long cosim_run(double *x, const double *p, long steps, double h, long every, double *rows, double *y) {{
    double xs[DIM(NX)], k[{stages}][DIM(NX)];
    long n, row = 0;
    int i;
    for (n = 0; n <= steps; n++) {{
        double t = n * h;
        outputs(t, x, p, y);
        for (i = 0; i < NY; i++) if (!isfinite(y[i])) return row;
        for (i = 0; i < NX; i++) if (!isfinite(x[i])) return row;
        if (n % every == 0 || n == steps) {{
            for (i = 0; i < NY; i++) rows[row * NY + i] = y[i];
            row++;
        }}
        if (n == steps) break;
{chr(10).join(stage_code)}
        for (i = 0; i < NX; i++) x[i] += h * ({update});
    }}
    return row;
}}
"""

    def run(self, simulation: Simulation) -> Result:
        d = self.diagram
        if simulation.solver != d.simulation.solver:
            raise CosimError("the compiled model was generated for another solver")
        steps = int(round(simulation.t_end / simulation.step))
        every = max(1, int(simulation.record_every))
        recorded = [k for k in range(0, steps + 1, every)] + ([steps] if steps % every else [])
        rows = np.zeros((len(recorded), self.n_y))
        x = self.x0.copy()
        started = clock.perf_counter()
        done = self._lib.cosim_run(x, self.parameters, steps, simulation.step, every, rows, np.zeros(max(1, self.n_y)))
        wall = clock.perf_counter() - started
        columns, infos, column = [], {}, 0
        layout, start = {}, 0
        for name in d.order:
            for port in d.blocks[name].output_ports():
                layout[(name, port.name)] = (start, port.size)
                start += port.size
        for e in d.record:
            first, size = layout[(e.block, e.port)]
            picked = list(range(first, first + size)) if e.index is None else [first + e.index]
            port = d.output_port(e)
            infos[str(e)] = SignalInfo(str(e), slice(column, column + len(picked)), port.unit, port.description)
            columns += picked
            column += len(picked)
        status, message = "completed", ""
        times = np.array(recorded, dtype=float) * simulation.step
        if done < len(recorded):
            status, message = "diverged", "a signal or state is not finite after t = " \
                f"{times[done - 1] if done else 0.0:.6g} s"
        return Result(times[:done], rows[:done][:, columns], infos, status=status,
                      message=message, wall_time=wall,
                      info={"engine": "compiled", "compile_s": self.compile_time, "cached": self.cached})


def compile_diagram(diagram: Diagram) -> CompiledModel | None:
    """The compiled model, or None when the diagram needs the Python master."""
    return None if why_not_compiled(diagram) else CompiledModel(diagram)
