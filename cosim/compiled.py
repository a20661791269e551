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
from cosim.result import Result
from cosim.solvers import SOLVER_TABLEAUS

__all__ = ["CompiledModel", "Fmi2Slave", "GeneratedModel", "Kernel", "compile_diagram", "structure_key",
           "why_not_compiled", "why_not_hybrid"]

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
    """The code generators' own sources and sympy's version (its cse and printers), read as
    files: a cache hit needs no sympy import."""
    from importlib.metadata import version

    here = Path(__file__).resolve().parent
    digest = hashlib.sha256(f"{_GENERATOR} sympy {version('sympy')}".encode())
    for source in (here / "compiled.py", here / "generated.py", here / "lowering.py", here / "layout.py",
                   here.parent / "blocks" / "symbolic.py"):
        digest.update(source.read_bytes())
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


class Fmi2Slave(ctypes.Structure):
    """An external block of a hybrid run that compiled code steps itself: an FMI 2.0
    co-simulation instance (``fmi2Component``), its fmi2SetReal/fmi2GetReal/fmi2DoStep, the
    value references of its inputs and outputs (all Real, in port order), every how many
    communication points it steps and by how long (s). ``FmuBlock.fmi2_slave()`` makes one."""

    _fields_ = [("component", ctypes.c_void_p), ("set_real", ctypes.c_void_p), ("get_real", ctypes.c_void_p),
                ("do_step", ctypes.c_void_p), ("in_vr", ctypes.POINTER(ctypes.c_uint)),
                ("out_vr", ctypes.POINTER(ctypes.c_uint)), ("every", ctypes.c_long), ("interval", ctypes.c_double)]


class GeneratedModel:
    """A diagram's structure as generated code, cached on disk; subclasses say which language.

    ``run(simulation)`` runs the diagram it was built from; ``run(simulation, variant)`` runs
    another diagram of the same structure (its parameter values and start states)."""

    engine = ""
    suffix = ""  # of the cached artefact

    def __init__(self, diagram: Diagram, hybrid: bool = False) -> None:
        reason = why_not_hybrid(diagram) if hybrid else why_not_compiled(diagram)
        if reason:
            raise CosimError(f"cannot compile diagram '{diagram.name}': {reason}")
        self.diagram = diagram
        started = clock.perf_counter()
        self.key = structure_key(diagram)
        artefact = _cache_dir() / f"cosim_{self.key}{self.suffix}"
        layout_file = _cache_dir() / f"cosim_{self.key}.json"
        self.layout = json.loads(layout_file.read_text()) if artefact.exists() and layout_file.exists() else None
        self.cached = self.layout is not None and self._fits(diagram)
        if not self.cached:
            source, self.layout = self._generate(diagram)
            temporary = artefact.with_suffix(f".{os.getpid()}.tmp")
            self._build(source, artefact, temporary)
            temporary.replace(artefact)
            layout_temporary = layout_file.with_suffix(f".layout.{os.getpid()}.tmp")
            layout_temporary.write_text(json.dumps(self.layout))
            layout_temporary.replace(layout_file)
        self.n_y = self.layout["n_y"]
        self._load(artefact)
        self.compile_time = clock.perf_counter() - started

    def _generate(self, diagram: Diagram) -> tuple[str, dict]:
        raise NotImplementedError

    def _build(self, source: str, artefact: Path, temporary: Path) -> None:
        """Write what ``_load`` loads to ``temporary`` (moved to ``artefact`` afterwards)."""
        raise NotImplementedError

    def _load(self, artefact: Path) -> None:
        raise NotImplementedError

    def _execute(self, x: np.ndarray, p: np.ndarray, steps: int, h: float, every: int, record: np.ndarray,
                 rows: np.ndarray, kept: np.ndarray, slaves) -> tuple[int, int, float, str | None, str]:
        """Run from x; returns the rows written, the failed guard (-1: none) and the time it
        stopped, and where it knows why it stopped early, the status and message (else None:
        completed, or diverged when fewer rows than asked were written)."""
        raise NotImplementedError

    @staticmethod
    def _sizes(diagram: Diagram) -> tuple[int, int]:
        blocks = [diagram.blocks[n] for n in diagram.order]
        return (sum(b.initial_state().size for b in blocks),
                sum(p.size for b in blocks for p in b.output_ports()))

    def _fits(self, diagram: Diagram) -> bool:
        return (self.layout.get("generator") == _GENERATOR
                and [self.layout["n_x"], self.layout["n_y"]] == list(self._sizes(diagram)))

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

    def run(self, simulation: Simulation, variant: Diagram | None = None, slaves=None) -> Result:
        """Run ``variant`` (default: the diagram it was built from); ``slaves`` (compiled,
        hybrid) are the started external blocks' ``Fmi2Slave`` handles, in diagram order."""
        d = variant if variant is not None else self.diagram
        if simulation.solver != self.diagram.simulation.solver:
            raise CosimError("the compiled model was generated for another solver")
        if variant is not None and structure_key(variant) != self.key:
            raise CosimError(f"diagram '{variant.name}' does not have the structure this model was compiled for")
        from cosim.layout import signal_layout

        p, x = self.values(d)
        steps = int(round(simulation.t_end / simulation.step))
        every = max(1, int(simulation.record_every))
        recorded = list(range(0, steps + 1, every)) + ([steps] if steps % every else [])
        columns, infos = signal_layout(d).recorded(d)
        record = np.array(columns, dtype=np.int64)
        rows = np.zeros((len(recorded), len(columns)))
        kept = np.zeros(self.layout["n_y"] + self.layout["n_x"] + len(self.layout["guards"]) + 1)
        started = clock.perf_counter()
        done, failure, t_stop, status, message = self._execute(x, p, steps, simulation.step, every, record, rows,
                                                               kept, slaves)
        wall = clock.perf_counter() - started
        times = np.array(recorded, dtype=float) * simulation.step
        if failure >= 0:
            status = "failed"
            block, text = self._guard_failure(failure, t_stop, kept, p)
            message = f"block '{block}' at t = {t_stop:.6g} s: {text}"
        elif status == "interrupted":
            message = f"interrupted at t = {t_stop:.6g} s"
        elif status is None and done < len(recorded):
            status, message = "diverged", \
                f"a signal or state is not finite after t = {times[done - 1] if done else 0.0:.6g} s"
        return Result(times[:done], rows[:done], infos, status=status or "completed", message=message,
                      wall_time=wall,
                      info={"engine": self.engine, "compile_s": self.compile_time, "cached": self.cached})


class CompiledModel(GeneratedModel):
    """A diagram's structure compiled to one shared library (C, gcc)."""

    engine = "compiled"
    suffix = ".so"

    def _build(self, source: str, artefact: Path, temporary: Path) -> None:
        c_file = artefact.with_suffix(f".{os.getpid()}.c")  # processes compiling the same key (sweep workers)
        c_file.write_text(source)
        try:
            done = subprocess.run(["gcc", "-O2", "-shared", "-fPIC", "-std=c99", "-o", str(temporary), str(c_file),
                                   "-lm"], capture_output=True, text=True)
        except FileNotFoundError:
            raise CosimError("the compiled engine needs gcc on PATH; engine='python' runs without a compiler") from None
        if done.returncode != 0:
            raise CosimError(f"compiling diagram '{self.diagram.name}' failed:\n{done.stderr.strip()}")
        c_file.replace(artefact.with_suffix(".c"))  # kept beside the library, to read

    def _load(self, artefact: Path) -> None:
        self._lib = ctypes.CDLL(str(artefact))
        pointer = np.ctypeslib.ndpointer(dtype=np.float64, flags="C_CONTIGUOUS")
        indices = np.ctypeslib.ndpointer(dtype=np.int64, flags="C_CONTIGUOUS")
        long = ctypes.c_long
        self._lib.cosim_run.argtypes = [pointer, pointer, long, long, long, ctypes.c_double, long, indices, long,
                                        pointer, long, pointer, ctypes.POINTER(long), ctypes.POINTER(ctypes.c_double),
                                        pointer]
        self._lib.cosim_run.restype = ctypes.c_long
        address, real = ctypes.c_void_p, ctypes.c_double
        self._lib.cosim_outputs.argtypes = [real, address, address, address, address]
        self._lib.cosim_step.argtypes = [real, address, address, address, real, address, ctypes.POINTER(real)]
        self._lib.cosim_outputs.restype = self._lib.cosim_step.restype = ctypes.c_long
        if hasattr(self._lib, "cosim_run_slaves"):
            self._lib.cosim_run_slaves.argtypes = [*self._lib.cosim_run.argtypes, ctypes.POINTER(Fmi2Slave), indices]
            self._lib.cosim_run_slaves.restype = ctypes.c_long

    #: communication points per call into the library: Ctrl-C is honoured between calls
    CHUNK = 20_000

    def _execute(self, x, p, steps, h, every, record, rows, kept, slaves):
        failure, t_failure = ctypes.c_long(-1), ctypes.c_double(0.0)
        S = np.zeros(max(1, self.layout["n_y"]))  # kept across chunks: held external outputs live here
        common = (h, every, record, len(record), rows)
        if slaves is not None:
            handles = (Fmi2Slave * max(1, len(slaves)))(*slaves)
            slave_failure = np.full(3, -1, dtype=np.int64)  # which slave, which call, the status
        row, first = 0, 0
        try:
            while first <= steps:
                last = min(steps, first + self.CHUNK - 1)
                due = last // every + 1 + (1 if last == steps and steps % every else 0)  # rows after t_last
                if slaves is None:
                    row = self._lib.cosim_run(x, p, first, last, steps, *common, row, S, ctypes.byref(failure),
                                              ctypes.byref(t_failure), kept)
                else:
                    row = self._lib.cosim_run_slaves(x, p, first, last, steps, *common, row, S, ctypes.byref(failure),
                                                     ctypes.byref(t_failure), kept, handles, slave_failure)
                    if slave_failure[0] >= 0:
                        which, call, status = (int(v) for v in slave_failure)
                        name = self.layout["externals"][which]
                        what = ("fmi2GetReal", "fmi2SetReal", "fmi2DoStep")[call]
                        error = self.diagram.blocks[name].slave_error(what, t_failure.value, status)
                        return row, -1, t_failure.value, "failed", \
                            f"block '{name}' at t = {t_failure.value:.6g} s: {error}"
                if failure.value >= 0 or row < due:
                    break
                first = last + 1
        except KeyboardInterrupt:
            return row, -1, first * h, "interrupted", ""
        return row, failure.value, t_failure.value, None, ""

    def _generate(self, diagram: Diagram) -> tuple[str, dict]:
        """C that mirrors the Python master operation by operation: each block's expressions
        are cse'd and printed exactly as ``SymbolicBlock`` lambdifies them (same temporaries,
        same term order), over a signal vector laid out as the master's, so both engines round
        alike."""
        from cosim.lowering import CPrinter, c_reference, lower, print_assignments

        lowered = lower(diagram)
        functions, output_calls, derivative_calls = [], [], []
        for lb in lowered.blocks:
            render = {symbol: c_reference(ref) for symbol, ref in lb.refs.items()}
            i = lb.index
            body = print_assignments(lb.outputs, CPrinter, render, "tmp{}", "    const double {} = {};",
                                     "    {} = {};", "S[{}]")
            body += print_assignments(lb.guards, CPrinter, render, "gtmp{}", "    const double {} = {};",
                                      "    {} = {};", "g[{}]")
            functions.append(f"/* block {i}: {lb.type_name} */\n"
                             f"static void outputs_{i}(double t, const double *x, const double *p, double *S, "
                             f"double *g) {{\n    (void)t; (void)x; (void)p; (void)S; (void)g;\n"
                             + "\n".join(body) + "\n}\n")
            output_calls.append(f"    outputs_{i}(t, x, p, S, g);")
            if lb.derivatives.reduced:
                body = print_assignments(lb.derivatives, CPrinter, render, "tmp{}", "    const double {} = {};",
                                         "    {} = {};", "dx[{}]")
                functions.append(f"static void derivatives_{i}(double t, const double *x, const double *p, "
                                 f"const double *S, double *dx) {{\n    (void)t; (void)x; (void)p; (void)S;\n"
                                 + "\n".join(body) + "\n}\n")
                derivative_calls.append(f"    derivatives_{i}(t, x, p, S, dx);")
        for e, block in enumerate(lowered.externals):
            functions.append(self._slave_functions(e, block))
        layout = {"generator": _GENERATOR, "n_x": lowered.n_x, "n_y": lowered.layout.size,
                  "parameters": lowered.parameters, "guards": lowered.guards,
                  "externals": [block.name for block in lowered.externals]}
        return self._source(functions, output_calls, derivative_calls, lowered.n_x, lowered.layout.size,
                            len(lowered.guards), len(lowered.externals)), layout

    @staticmethod
    def _slave_functions(e: int, block) -> str:
        """Read the outputs of external block ``e``; set its inputs and step it (the call that
        failed in ``*call``: 1 fmi2SetReal, 2 fmi2DoStep)."""
        from cosim.lowering import c_reference

        n_in, n_out = len(block.inputs), block.n_outputs
        read = f"return s->get_real(s->component, s->out_vr, {n_out}, S + {block.first_output});" if n_out \
            else "return 0;"
        lines = [f"/* external block {e}: {n_in} inputs, {n_out} outputs */",
                 f"static int slave_outputs_{e}(const Slave *s, double *S) {{",
                 "    (void)s; (void)S;",
                 f"    {read}",
                 "}",
                 f"static int slave_step_{e}(const Slave *s, const double *S, double t, int *call) {{",
                 f"    double u[DIM({n_in})];",
                 "    (void)S; (void)u;"]
        lines += [f"    u[{k}] = {c_reference(ref)};" for k, ref in enumerate(block.inputs)]
        if n_in:
            lines += ["    *call = 1;",
                      f"    {{ int status = s->set_real(s->component, s->in_vr, {n_in}, u);",
                      "      if (status > 1) return status; }"]
        lines += ["    *call = 2;", "    return s->do_step(s->component, t, s->interval, 1);", "}", ""]
        return "\n".join(lines)

    def _source(self, functions, output_calls, derivative_calls, n_x: int, n_s: int, n_g: int,
                n_slaves: int) -> str:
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
        source = f"""/* diagram {self.diagram.name}: generated by {_GENERATOR}; {tableau.name} */
#include <math.h>
#include <stddef.h>
#ifndef M_PI
#define M_PI 3.14159265358979323846
#endif
#define NX {n_x}
#define NS {n_s}
#define NG {n_g}
#define DIM(n) ((n) > 0 ? (n) : 1)

/* an external block stepped through the FMI 2.0 co-simulation API (cosim.compiled.Fmi2Slave) */
typedef int (*fmi2_set_real)(void *, const unsigned int *, size_t, const double *);
typedef int (*fmi2_get_real)(void *, const unsigned int *, size_t, double *);
typedef int (*fmi2_do_step)(void *, double, double, int);
typedef struct {{
    void *component;
    fmi2_set_real set_real;
    fmi2_get_real get_real;
    fmi2_do_step do_step;
    const unsigned int *in_vr, *out_vr;
    long every;
    double interval;
}} Slave;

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

{{run_loop}}
"""
        return source.replace("{run_loop}", self._run_loop(stages, update, n_slaves))

    @staticmethod
    def _run_loop(stages: list[str], update: str, n_slaves: int) -> str:
        """cosim_run and, with external blocks, cosim_run_slaves: the same loop, where the
        external blocks are stepped through their Slave handles as the master steps them."""
        def loop(name: str, extra: str, before_outputs: str, before_stages: str, locals_: str) -> str:
            return f"""
/* Communication points first..last of 0..steps, from x (advanced in place) and S (the signals,
   kept by the caller between calls). rows: the signals S[record[j]] at t_k = k h for k a
   multiple of every, and the last; returns the rows written so far, from row (fewer than due
   when a value became non-finite or a guard failed: the rows before).
   failure: -1, or the index of the guard that failed (at t_failure). */
long {name}(double *x, const double *p, long first, long last, long steps, double h, long every,
               const long *record, long n_record, double *rows, long row, double *S, long *failure, double *t_failure,
               double *kept{extra}) {{
    double xs[DIM(NX)], k[{len(stages)}][DIM(NX)], g[DIM(NG)];
    long n, j;
    int i;{locals_}
    *failure = -1;
    for (n = first; n <= last; n++) {{
        double t = n * h, ti;
        (void)ti;{before_outputs}
        outputs(t, x, p, S, g);
        if ((*failure = failed(g)) >= 0) {{ *t_failure = t; keep(kept, S, x, g); return row; }}
        for (i = 0; i < NS; i++) if (!isfinite(S[i])) return row;
        for (i = 0; i < NX; i++) if (!isfinite(x[i])) return row;
        if (n % every == 0 || n == steps) {{
            for (j = 0; j < n_record; j++) rows[row * n_record + j] = S[record[j]];
            row++;
        }}
        if (n == steps) break;{before_stages}
{chr(10).join(stages)}
        for (i = 0; i < NX; i++) {{{update} }}
    }}
    return row;
}}
"""
        text = loop("cosim_run", "", "", "", "")
        if n_slaves:
            fail = "{{ slave_failure[0] = {e}; slave_failure[1] = call; slave_failure[2] = status; " \
                   "*t_failure = t; return row; }}"
            outputs = "".join(f"\n        call = 0;\n        if (n % slaves[{e}].every == 0 && "
                              f"(status = slave_outputs_{e}(&slaves[{e}], S)) > 1) " + fail.format(e=e)
                              for e in range(n_slaves))
            steps = "".join(f"\n        if (n % slaves[{e}].every == 0 && "
                            f"(status = slave_step_{e}(&slaves[{e}], S, t, &call)) > 1) " + fail.format(e=e)
                            for e in range(n_slaves))
            text += loop("cosim_run_slaves", ", const Slave *slaves, long *slave_failure", outputs, steps,
                         "\n    int status = 0, call = 0;")
        return text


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


def run_with_slaves(model: CompiledModel, diagram: Diagram, simulation: Simulation) -> Result | None:
    """A hybrid run in one C loop: the external blocks (all of them FMI 2.0 co-simulation FMUs
    with Real ports and no feedthrough) started here and stepped by the compiled code through
    their ``fmi2_slave()`` handles, exactly where the Python master would step them. None when
    some external block cannot be stepped so (the caller runs the Python master instead)."""
    externals = [diagram.blocks[name] for name in model.layout.get("externals", [])]
    if not externals or not all(hasattr(block, "fmi2_slave") for block in externals):
        return None
    started = []
    try:
        try:
            for block in externals:
                block.start(simulation.step)
                started.append(block)
            handles = [block.fmi2_slave() for block in externals]
        except Exception:  # the Python master starts them again and words the error
            return None
        if any(handle is None for handle in handles):
            return None
        return model.run(simulation, slaves=handles)
    finally:
        for block in reversed(started):
            try:
                block.stop()
            except Exception:  # noqa: S110 - a failing clean-up must not hide the run's outcome
                pass


def compile_diagram(diagram: Diagram) -> CompiledModel | None:
    """The compiled model, or None when the diagram needs the Python master."""
    return None if why_not_compiled(diagram) else CompiledModel(diagram)
