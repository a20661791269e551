"""The compiled engine: a diagram whose blocks all have a symbolic form (``equations()``) and run
continuous is generated as one C loop, from the same composed expressions the FMU exporter uses.

Same semantics as ``Master.run`` (fixed-step Runge-Kutta from the master's tableau, outputs at
every stage from the stage state, every output recorded at t_k = k h, a stop at the first
non-finite value, guards checked where the Python master checks them). Parameter values and
initial states are run-time arguments, so variants of one diagram (other gains, other seeds)
share one library. The library is cached on disk (``$COSIM_CACHE`` or ``~/.cache/cosim``) under
a key of the diagram's structure: block types and the source of their classes, structural
parameters (``Parameter.is_structural``) and array shapes, connections, solver. A second run
with the same structure loads it without sympy or gcc.
With ``hybrid=True`` the blocks without a symbolic form (co-simulation FMUs, sampled blocks)
stay with the Python master and the rest is a ``Kernel`` it calls in place; anything else runs
on the Python master alone.
"""

from __future__ import annotations

import ctypes
import hashlib
import inspect
import json
import os
import subprocess
import time as clock
from functools import cache
from pathlib import Path

import numpy as np

from blocks.base import Block
from blocks.symbolic import parameter_value
from cosim.diagram import Diagram, Simulation
from cosim.errors import CosimError
from cosim.result import Result, SignalInfo
from cosim.solvers import SOLVER_TABLEAUS

__all__ = ["CompiledModel", "Kernel", "compile_diagram", "structure_key", "why_not_compiled", "why_not_hybrid"]

_GENERATOR = "cosim.compiled/3"


def has_symbolic_form(block: Block) -> bool:
    """Whether the block implements ``equations()`` (checked on the class: building the
    equations is not needed, and a cache hit needs none)."""
    return type(block).equations is not Block.equations


def compiled_blocks(diagram: Diagram) -> list[str]:
    """The blocks a compiled kernel evaluates (those with a symbolic form), in diagram order."""
    return [name for name in diagram.order if has_symbolic_form(diagram.blocks[name])]


def why_not_hybrid(diagram: Diagram) -> str | None:
    """None when the diagram can run hybrid: its continuous blocks all compiled (one kernel), the
    other blocks stepped by the Python master; these must be held between communication points
    (co-simulation FMUs, sampled blocks), have no continuous state and no direct feedthrough."""
    external = [n for n, b in diagram.blocks.items() if not has_symbolic_form(b)]
    if not external or len(external) == len(diagram.blocks):
        return "nothing to compile" if external else "every block compiles: use the compiled engine"
    for name, block in diagram.blocks.items():
        kind = block.sample_time.kind
        if name not in external:
            if kind != "continuous":
                return f"block '{name}' runs {block.sample_time}"
        elif kind not in ("fixed_in_minor_step", "discrete") or any(block.feedthrough().values()):
            return f"block '{name}' ({type(block).__name__}) runs {block.sample_time} or has direct feedthrough"
    return None


def why_not_compiled(diagram: Diagram) -> str | None:
    """None when the compiled engine can run the diagram, else the reason (for run.json)."""
    for name in diagram.order:
        block = diagram.blocks[name]
        if block.sample_time.kind != "continuous":
            return f"block '{name}' runs {block.sample_time}"
        if not has_symbolic_form(block):
            return f"block '{name}' ({type(block).__name__}) has no symbolic equations"
    return None


@cache
def _class_source_digest(cls: type) -> str:
    """Digest of the source files of a block class and its bases: code changes invalidate."""
    digest = hashlib.sha256()
    for klass in cls.__mro__:
        try:
            digest.update(Path(inspect.getsourcefile(klass)).read_bytes())
        except (TypeError, OSError):
            digest.update(klass.__qualname__.encode())
    return digest.hexdigest()


@cache
def _generator_digest() -> str:
    import sympy

    from fmu import export

    digest = hashlib.sha256(f"{_GENERATOR} sympy {sympy.__version__}".encode())
    for module in (__file__, export.__file__):
        digest.update(Path(module).read_bytes())
    return digest.hexdigest()


def structure_key(diagram: Diagram) -> str:
    """What the generated code depends on; parameter values and start states are not in it."""
    parts: list[object] = [_generator_digest(), diagram.simulation.solver]
    for name in diagram.order:
        block = diagram.blocks[name]
        structural = []
        for p in block.parameters:
            value = block.params[p.name]
            if p.is_structural:
                structural.append((p.name, repr(value.tolist() if hasattr(value, "tolist") else value)))
            elif hasattr(value, "shape"):
                structural.append((p.name, tuple(value.shape)))
        parts.append((name, type(block).__module__, type(block).__qualname__, _class_source_digest(type(block)),
                      block.width, structural, [(p.name, p.size, repr(p.default)) for p in block.input_ports()],
                      [(p.name, p.size) for p in block.output_ports()]))
    parts.append(sorted((str(c.source), str(c.target)) for c in diagram.connections))
    return hashlib.sha256(repr(parts).encode()).hexdigest()[:32]


def _cache_dir() -> Path:
    folder = Path(os.environ.get("COSIM_CACHE", Path.home() / ".cache" / "cosim"))
    folder.mkdir(parents=True, exist_ok=True)
    return folder


class CompiledModel:
    """A diagram's structure compiled to one shared library.

    ``run(simulation)`` runs the diagram it was built from; ``run(simulation, variant)`` runs
    another diagram of the same structure (its parameter values and start states)."""

    def __init__(self, diagram: Diagram, hybrid: bool = False) -> None:
        reason = why_not_hybrid(diagram) if hybrid else why_not_compiled(diagram)
        if reason:
            raise CosimError(f"cannot compile diagram '{diagram.name}': {reason}")
        self.diagram = diagram
        started = clock.perf_counter()
        self.key = structure_key(diagram)
        library = _cache_dir() / f"cosim_{self.key}.so"
        layout_file = library.with_suffix(".json")
        self.layout = json.loads(layout_file.read_text()) if library.exists() and layout_file.exists() else None
        self.cached = self.layout is not None and self._fits(diagram)
        if not self.cached:
            source, self.layout = self._generate(diagram)
            c_file = library.with_suffix(".c")
            c_file.write_text(source)
            temporary = library.with_suffix(f".{os.getpid()}.tmp")
            done = subprocess.run(["gcc", "-O2", "-shared", "-fPIC", "-std=c99", "-o", str(temporary), str(c_file),
                                   "-lm"], capture_output=True, text=True)
            if done.returncode != 0:
                raise CosimError(f"compiling diagram '{diagram.name}' failed:\n{done.stderr.strip()}")
            temporary.replace(library)
            layout_temporary = layout_file.with_suffix(f".{os.getpid()}.tmp")
            layout_temporary.write_text(json.dumps(self.layout))
            layout_temporary.replace(layout_file)
        self.n_y = self.layout["n_y"]
        self._lib = ctypes.CDLL(str(library))
        pointer = np.ctypeslib.ndpointer(dtype=np.float64, flags="C_CONTIGUOUS")
        indices = np.ctypeslib.ndpointer(dtype=np.int64, flags="C_CONTIGUOUS")
        self._lib.cosim_run.argtypes = [pointer, pointer, ctypes.c_long, ctypes.c_double, ctypes.c_long, indices,
                                        ctypes.c_long, pointer, ctypes.POINTER(ctypes.c_long),
                                        ctypes.POINTER(ctypes.c_double), pointer]
        self._lib.cosim_run.restype = ctypes.c_long
        address, real = ctypes.c_void_p, ctypes.c_double
        self._lib.cosim_outputs.argtypes = [real, address, address, address, address]
        self._lib.cosim_step.argtypes = [real, address, address, address, real, address, ctypes.POINTER(real)]
        self._lib.cosim_outputs.restype = self._lib.cosim_step.restype = ctypes.c_long
        self.compile_time = clock.perf_counter() - started

    @staticmethod
    def _sizes(diagram: Diagram) -> tuple[int, int]:
        blocks = [diagram.blocks[n] for n in diagram.order]
        return (sum(b.initial_state().size for b in blocks),
                sum(p.size for b in blocks for p in b.output_ports()))

    def _fits(self, diagram: Diagram) -> bool:
        return (self.layout.get("generator") == _GENERATOR
                and [self.layout["n_x"], self.layout["n_y"]] == list(self._sizes(diagram)))

    def _generate(self, diagram: Diagram) -> tuple[str, dict]:
        """C that mirrors the Python master operation by operation: each block's expressions
        are cse'd and printed exactly as ``SymbolicBlock`` lambdifies them (same temporaries,
        same term order), over a signal vector laid out as the master's, so both engines round
        alike."""
        import sympy as sp
        from sympy.printing.c import C99CodePrinter

        from blocks.symbolic import equations_of, square_as_product

        class Printer(C99CodePrinter):
            def __init__(self, names: dict) -> None:
                super().__init__()
                self.names = names

            def _print_Symbol(self, symbol):  # noqa: N802 - sympy's printer protocol
                return self.names[symbol] if symbol in self.names else super()._print_Symbol(symbol)

            def _print_Pow(self, expr):  # noqa: N802
                return square_as_product(self, expr) or super()._print_Pow(expr)

        def assignments(targets: list[str], exprs: list, names: dict) -> list[str]:
            if not exprs:
                return []
            common, reduced = sp.cse(exprs, list=False)
            local = dict(names)
            lines = []
            for k, (symbol, expr) in enumerate(common):
                lines.append(f"    const double tmp{k} = {Printer(local).doprint(expr)};")
                local[symbol] = f"tmp{k}"
            printer = Printer(local)
            return lines + [f"    {target} = {printer.doprint(expr)};" for target, expr in zip(targets, reduced)]

        signals: dict[tuple[str, str], int] = {}
        n_s = 0
        for name in diagram.order:
            for port in diagram.blocks[name].output_ports():
                signals[(name, port.name)] = n_s
                n_s += port.size
        slots: dict[tuple[str, str], list[int | None]] = {
            (name, port.name): [None] * port.size
            for name in diagram.order for port in diagram.blocks[name].input_ports()}
        for c in diagram.connections:  # element by element, as the master's input slots
            start = signals[(c.source.block, c.source.port)]
            sources = [start + c.source.index] if c.source.index is not None else None
            target = slots[(c.target.block, c.target.port)]
            positions = range(len(target)) if c.target.index is None else [c.target.index]
            for k, position in enumerate(positions):
                target[position] = sources[k] if sources is not None else start + k
        functions, output_calls, derivative_calls = [], [], []
        parameters, guards = [], []
        x_offset = 0
        for i, name in enumerate(diagram.order):
            block = diagram.blocks[name]
            eq = equations_of(block)
            if eq is None:  # an external block (hybrid runs): its signals are written from outside
                continue
            names = {eq.time: "t"}
            names.update({s: f"x[{x_offset + k}]" for k, s in enumerate(eq.states)})
            for pname, symbol in eq.parameters.items():
                names[symbol] = f"p[{len(parameters)}]"
                parameters.append([name, pname])
            for port in block.input_ports():
                default = np.broadcast_to(np.asarray(0.0 if port.default is None else port.default, float),
                                          (port.size,))
                for symbol, slot, value in zip(eq.inputs[port.name], slots[(name, port.name)], default):
                    names[symbol] = f"S[{slot}]" if slot is not None else f"({float(value)!r})"
            outputs = [e for port in eq.outputs.values() for e in port]
            first = signals[(name, block.output_ports()[0].name)] if block.output_ports() else 0
            body = assignments([f"S[{first + k}]" for k in range(len(outputs))], outputs, names)
            body += assignments([f"g[{len(guards) + k}]" for k in range(len(eq.guards))], [g for g, _ in eq.guards],
                                names)
            guards += [[name, message, str(expr), sorted([str(v), names[v]] for v in expr.free_symbols if v in names)]
                       for expr, message in eq.guards]
            functions.append(f"/* {name}: {type(block).__name__} */\n"
                             f"static void outputs_{i}(double t, const double *x, const double *p, double *S, "
                             f"double *g) {{\n    (void)t; (void)x; (void)p; (void)S; (void)g;\n"
                             + "\n".join(body) + "\n}\n")
            output_calls.append(f"    outputs_{i}(t, x, p, S, g);")
            if eq.derivatives:
                body = assignments([f"dx[{x_offset + k}]" for k in range(len(eq.derivatives))], eq.derivatives, names)
                functions.append(f"static void derivatives_{i}(double t, const double *x, const double *p, "
                                 f"const double *S, double *dx) {{\n    (void)t; (void)x; (void)p; (void)S;\n"
                                 + "\n".join(body) + "\n}\n")
                derivative_calls.append(f"    derivatives_{i}(t, x, p, S, dx);")
            x_offset += len(eq.states)
        layout = {"generator": _GENERATOR, "n_x": x_offset, "n_y": n_s, "parameters": parameters, "guards": guards}
        return self._source(functions, output_calls, derivative_calls, x_offset, n_s, len(guards)), layout

    def _source(self, functions, output_calls, derivative_calls, n_x: int, n_s: int, n_g: int) -> str:
        tableau = SOLVER_TABLEAUS[self.diagram.simulation.solver]
        stages = []
        for i in range(len(tableau.b)):
            if i == 0:
                stages.append("        derivatives(t, x, p, S, k[0]);")
                continue
            increments = "".join(f" xs[i] += (h * {tableau.a[i][j]!r}) * k[{j}][i];"
                                 for j in range(i) if tableau.a[i][j])
            stages.append(
                f"        for (i = 0; i < NX; i++) {{ xs[i] = x[i];{increments} }}\n"
                f"        ti = t + {tableau.c[i]!r} * h;\n"
                f"        outputs(ti, xs, p, S, g);\n"
                f"        if ((*failure = failed(g)) >= 0) {{ *t_failure = ti; keep(kept, S, xs, g); return row; }}\n"
                f"        derivatives(ti, xs, p, S, k[{i}]);")
        update = "".join(f" x[i] += (h * {b!r}) * k[{j}][i];" for j, b in enumerate(tableau.b))
        return f"""/* diagram {self.diagram.name}: generated by {_GENERATOR}; {tableau.name} */
#include <math.h>
#ifndef M_PI
#define M_PI 3.14159265358979323846
#endif
#define NX {n_x}
#define NS {n_s}
#define NG {n_g}
#define DIM(n) ((n) > 0 ? (n) : 1)

{chr(10).join(functions)}
static void outputs(double t, const double *x, const double *p, double *S, double *g) {{
{chr(10).join(output_calls)}
}}

static void derivatives(double t, const double *x, const double *p, const double *S, double *dx) {{
    (void)t; (void)x; (void)p; (void)S; (void)dx;
{chr(10).join(derivative_calls)}
}}

/* the first guard that is not >= 0, or -1 */
static long failed(const double *g) {{
    long i;
    (void)g;
    for (i = 0; i < NG; i++) if (!(g[i] >= 0.0)) return i;
    return -1;
}}

/* where a guard failed: the signals, the state and the guards, for the message */
static void keep(double *kept, const double *S, const double *x, const double *g) {{
    int i;
    for (i = 0; i < NS; i++) kept[i] = S[i];
    for (i = 0; i < NX; i++) kept[NS + i] = x[i];
    for (i = 0; i < NG; i++) kept[NS + NX + i] = g[i];
}}

/* Kernel entry points for a hybrid run (the Python master steps the other blocks and owns S
   and x): outputs at t, then one step from t; both return -1 or the failed guard, and keep
   the signals, state and guards where it failed. */
long cosim_outputs(double t, const double *x, const double *p, double *S, double *kept) {{
    double g[DIM(NG)];
    long failure;
    outputs(t, x, p, S, g);
    if ((failure = failed(g)) >= 0) keep(kept, S, x, g);
    return failure;
}}

long cosim_step(double t, double *x, const double *p, double *S, double h, double *kept, double *t_failure) {{
    double xs[DIM(NX)], k[{len(tableau.b)}][DIM(NX)], g[DIM(NG)], ti;
    long row = -1, *failure = &row;
    int i;
    (void)ti;
{chr(10).join(stages)}
    for (i = 0; i < NX; i++) {{{update} }}
    return -1;
}}

/* rows: the signals S[record[j]] at t_k = k h for k a multiple of every, and the last; returns
   the rows written (fewer when a value became non-finite or a guard failed: the rows before).
   failure: -1, or the index of the guard that failed (at t_failure). */
long cosim_run(double *x, const double *p, long steps, double h, long every, const long *record, long n_record,
               double *rows, long *failure, double *t_failure, double *kept) {{
    double xs[DIM(NX)], k[{len(tableau.b)}][DIM(NX)], g[DIM(NG)], S[DIM(NS)];
    long n, j, row = 0;
    int i;
    *failure = -1;
    for (n = 0; n <= steps; n++) {{
        double t = n * h, ti;
        (void)ti;
        outputs(t, x, p, S, g);
        if ((*failure = failed(g)) >= 0) {{ *t_failure = t; keep(kept, S, x, g); return row; }}
        for (i = 0; i < NS; i++) if (!isfinite(S[i])) return row;
        for (i = 0; i < NX; i++) if (!isfinite(x[i])) return row;
        if (n % every == 0 || n == steps) {{
            for (j = 0; j < n_record; j++) rows[row * n_record + j] = S[record[j]];
            row++;
        }}
        if (n == steps) break;
{chr(10).join(stages)}
        for (i = 0; i < NX; i++) {{{update} }}
    }}
    return row;
}}
"""

    def _guard_failure(self, index: int, t: float, kept: np.ndarray, p: np.ndarray) -> tuple[str, str]:
        """(block, text) of a failed guard, worded as SymbolicBlock words it: the guard's value
        and the values of its symbols."""
        block, what, expr, symbols = self.layout["guards"][index]
        n_s, n_x = self.layout["n_y"], self.layout["n_x"]

        def value(c_name: str) -> float:
            if c_name == "t":
                return t
            kind, _, index = c_name.partition("[")
            if kind == "S":
                return float(kept[int(index[:-1])])
            if kind == "x":
                return float(kept[n_s + int(index[:-1])])
            if kind == "p":
                return float(p[int(index[:-1])])
            return float(c_name.strip("()"))  # an unconnected input's default

        where = ", ".join(f"{name} = {value(c):.6g}" for name, c in symbols)
        return block, f"{what}: {expr} = {kept[n_s + n_x + index]:.4g} < 0 at {where}"

    def values(self, diagram: Diagram) -> tuple[np.ndarray, np.ndarray]:
        """The parameter vector and start state of ``diagram`` (of this model's structure)."""
        p = np.array([parameter_value(diagram.blocks[block], name) for block, name in self.layout["parameters"]],
                     dtype=float)
        starts = [diagram.blocks[name].initial_state() for name in diagram.order]
        x0 = np.concatenate(starts) if starts else np.zeros(0)
        return p, np.ascontiguousarray(x0, dtype=float)

    def run(self, simulation: Simulation, variant: Diagram | None = None) -> Result:
        d = variant if variant is not None else self.diagram
        if simulation.solver != self.diagram.simulation.solver:
            raise CosimError("the compiled model was generated for another solver")
        if variant is not None and structure_key(variant) != self.key:
            raise CosimError(f"diagram '{variant.name}' does not have the structure this model was compiled for")
        p, x = self.values(d)
        steps = int(round(simulation.t_end / simulation.step))
        every = max(1, int(simulation.record_every))
        recorded = list(range(0, steps + 1, every)) + ([steps] if steps % every else [])
        layout, start = {}, 0
        for name in d.order:
            for port in d.blocks[name].output_ports():
                layout[(name, port.name)] = (start, port.size)
                start += port.size
        columns, infos = [], {}
        for e in d.record:
            first, size = layout[(e.block, e.port)]
            picked = list(range(first, first + size)) if e.index is None else [first + e.index]
            port = d.output_port(e)
            infos[str(e)] = SignalInfo(str(e), slice(len(columns), len(columns) + len(picked)), port.unit,
                                       port.description)
            columns += picked
        record = np.array(columns, dtype=np.int64)
        rows = np.zeros((len(recorded), len(columns)))
        failure, t_failure = ctypes.c_long(-1), ctypes.c_double(0.0)
        kept = np.zeros(self.layout["n_y"] + self.layout["n_x"] + len(self.layout["guards"]) + 1)
        started = clock.perf_counter()
        done = self._lib.cosim_run(x, p, steps, simulation.step, every, record, len(columns), rows,
                                   ctypes.byref(failure), ctypes.byref(t_failure), kept)
        wall = clock.perf_counter() - started
        status, message = "completed", ""
        times = np.array(recorded, dtype=float) * simulation.step
        if failure.value >= 0:
            status = "failed"
            block, text = self._guard_failure(failure.value, t_failure.value, kept, p)
            message = f"block '{block}' at t = {t_failure.value:.6g} s: {text}"
        elif done < len(recorded):
            status, message = "diverged", "a signal or state is not finite after t = " \
                f"{times[done - 1] if done else 0.0:.6g} s"
        return Result(times[:done], rows[:done], infos, status=status,
                      message=message, wall_time=wall,
                      info={"engine": "compiled", "compile_s": self.compile_time, "cached": self.cached})


class Kernel:
    """The compiled continuous group of a hybrid run, working in place on the Python master's
    signal vector S and continuous state X (same layouts)."""

    def __init__(self, model: CompiledModel, diagram: Diagram, S: np.ndarray, X: np.ndarray) -> None:
        self.model, self.names = model, set(compiled_blocks(diagram))
        self.p, _ = model.values(diagram)
        self.kept = np.zeros(model.layout["n_y"] + model.layout["n_x"] + len(model.layout["guards"]) + 1)
        self._S, self._X = S, X  # kept alive: the pointers below point into them
        self._pointers = [a.ctypes.data_as(ctypes.c_void_p) for a in (X, self.p, S, self.kept)]
        self._t_failure = ctypes.c_double(0.0)

    def outputs(self, t: float) -> tuple[str, float, str] | None:
        """Evaluate the compiled blocks' outputs at t; (block, t, message) where a guard failed."""
        x, p, S, kept = self._pointers
        failure = self.model._lib.cosim_outputs(t, x, p, S, kept)
        return None if failure < 0 else self._failure(failure, t)

    def step(self, t: float, h: float) -> tuple[str, float, str] | None:
        """Advance X from t to t + h (the other blocks' signals held in S)."""
        x, p, S, kept = self._pointers
        failure = self.model._lib.cosim_step(t, x, p, S, h, kept, ctypes.byref(self._t_failure))
        return None if failure < 0 else self._failure(failure, self._t_failure.value)

    def _failure(self, index: int, t: float) -> tuple[str, float, str]:
        block, text = self.model._guard_failure(index, t, self.kept, self.p)
        return block, t, text


def compile_diagram(diagram: Diagram) -> CompiledModel | None:
    """The compiled model, or None when the diagram needs the Python master."""
    return None if why_not_compiled(diagram) else CompiledModel(diagram)
