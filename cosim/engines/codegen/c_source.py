"""The C text of a diagram: its blocks' functions over the lowered equations (``lowering``), the
evaluations of ``cosim.engines.step``'s plan in order, and the tables the C runtime reads; the
step, the located events and the loops are the runtime's (``cosim/engines/runtime``: the
sub-step from the tableau, the locator, the loop solver in ``cosim_runtime.c``, the loop over
communication points in ``cosim_engine.c``), the same files every exported FMU builds on.

Entry points of the library (``cosim_engine.c``): ``cosim_run`` (communication points
first..last, recording rows; external blocks through their handles), ``cosim_constants``
(constant blocks, once before a run), and for a hybrid run under the Python master
``cosim_outputs`` (outputs at t_k) and ``cosim_step`` (updates and one step).
"""

from __future__ import annotations

from cosim.engines.codegen.c_events import event_functions, event_hooks
from cosim.engines.codegen.c_externals import model_functions, slave_functions
from cosim.engines.codegen.c_loops import loop_maxima, loop_name, loop_tables
from cosim.engines.codegen.lowering import (
    CPrinter,
    ExternalBlock,
    Lowered,
    LoweredBlock,
    always,
    c_reference,
    print_assignments,
)
from cosim.engines.codegen.model import GENERATOR
from cosim.engines.constants import c_defines
from cosim.engines.step import Timing

__all__ = ["c_source"]

_ARGS = "double t, const double *x, const double *d, const double *m, const double *p, double *r"


def _assign(block_assignments, render, temporary: str, target: str, rest=None) -> list[str]:
    return print_assignments(block_assignments, CPrinter, render, temporary, "    const double {} = {};",
                             "    {} = {};", target, rest)


def _block_functions(lb: LoweredBlock) -> str:
    render = {symbol: c_reference(ref) for symbol, ref in lb.refs.items()}
    i = lb.index
    rates = None if lb.rates_first is None else (lb.n_outputs, "r[{}]", lb.rates_first)
    body = _assign(lb.outputs, render, "tmp{}", "S[{}]", rates) + _assign(lb.guards, render, "gtmp{}", "g[{}]")
    text = (f"/* block {i}: {lb.name} ({lb.type_name}) */\n"
            f"static void outputs_{i}({_ARGS}, double *S, double *g) {{\n"
            "    (void)t; (void)x; (void)d; (void)m; (void)p; (void)r; (void)S; (void)g;\n" + "\n".join(body) + "\n}\n")
    if lb.events is not None:
        text += event_functions(lb)
    if lb.timing.continuous and lb.derivatives.reduced:
        body = _assign(lb.derivatives, render, "tmp{}", "dx[{}]")
        text += (f"static void derivatives_{i}({_ARGS}, const double *S, double *dx) {{\n"
                 "    (void)t; (void)x; (void)d; (void)m; (void)p; (void)r; (void)S;\n" + "\n".join(body) + "\n}\n")
    elif lb.has_update:
        n, first = lb.n_states, lb.first_state
        if lb.rates_first is not None:  # forward Euler on the rates its outputs computed
            body = [f"    d[{first + k}] = d[{first + k}] + {lb.interval!r} * r[{lb.rates_first + k}];"
                    for k in range(n)]
            scratch = "unused"
        elif lb.updates is not None:  # the block's own next state, all elements from the old state
            body = _assign(lb.updates, render, "tmp{}", "next[{}]")
            body += [f"    d[{first + k}] = next[{first + k}];" for k in range(n)]
            scratch = f"next[{first + n}]"
        else:  # forward Euler over the block's interval, as Block.update
            body = _assign(lb.derivatives, render, "tmp{}", "rate[{}]")
            body += [f"    d[{first + k}] = d[{first + k}] + {lb.interval!r} * rate[{k}];" for k in range(n)]
            scratch = f"rate[{n}]"
        text += (f"static void update_{i}(double t, const double *x, double *d, const double *p, double *r, "
                 f"const double *S) {{\n    double {scratch};\n    (void)t; (void)x; (void)p; (void)r; (void)S;"
                 f" (void){scratch.split('[')[0]};\n" + "\n".join(body) + "\n}\n")
    return text


def _hit(lb: LoweredBlock, held: list[str]) -> str:
    """The C condition of a held block's hit at point n (its every-value a run-time argument)."""
    return f"n % ev[{held.index(lb.name)}] == 0"


def _sequence(lowered: Lowered, sequence: tuple[Timing, ...], loops, held: list[str], at_point: bool) -> list[str]:
    """The evaluations of ``sequence`` in order (at a point: held blocks at their hits, model-exchange
    FMUs where the plan evaluates them), each loop's span replaced by the runtime's solve of it."""
    blocks = {lb.name: lb for lb in lowered.blocks}
    models = {block.name: e for e, block in enumerate(lowered.externals) if block.continuous}
    spans = {loop.span[0]: loop for loop in loops}
    # at a point, the stage blocks evaluated before any held one read what the step's last sub-step
    # read at this very point (the same state and held inputs): their outputs are there (M->current)
    first_held = next((k for k, t in enumerate(sequence) if not t.continuous or t.after is not None), len(sequence))
    reused = {k for k in range(first_held) if at_point and sequence[k].at_stages
              and not any(a <= k < b for a, b in (loop.span for loop in loops))}
    lines, i = [], 0
    while i < len(sequence):
        if i in spans:
            loop = spans[i]
            lines.append(f"    if ((f = cr_solve_loop(M, M->E, &{loop_name(loop)}, S, t, x, M->loop_tolerance, "
                         "M->loop_max_iterations)) != CR_OK) return f;")
            i = loop.span[1]
            continue
        timing = sequence[i]
        i += 1
        if timing.name in models:
            lines.append(f"    me_outputs_{models[timing.name]}(t, x, S);")
        lb = blocks.get(timing.name)
        if lb is None or timing.every == 0:
            continue
        call = f"outputs_{lb.index}(t, x, d, m, p, r, S, g);"
        if i - 1 in reused:
            call = f"if (!M->current) {call}"
        if always(timing) or not at_point:
            lines.append(f"    {call}")
        else:
            lines.append(f"    if (n % ev[{held.index(timing.after or timing.name)}] == 0) {call}")
    return lines


def _slave_hooks(externals: list[ExternalBlock]) -> str:
    """engine_slave_outputs, engine_slave_steps (engine_slave_macro_steps: every one over h, a
    step-controlled run's macro step) and engine_completed: the co-simulation slaves read
    and stepped at their hits, the model-exchange FMUs' completed steps (nothing without them)."""
    fail = ("{{ M->slave_failure[0] = {e}; M->slave_failure[1] = call; M->slave_failure[2] = status; return 1; }}")
    held = [e for e, block in enumerate(externals) if not block.continuous]
    outputs = "".join(f"\n    call = 0;\n    if (n % M->slaves[{e}].every == 0 && "
                      f"(status = slave_outputs_{e}(&M->slaves[{e}], M->S)) > 1) " + fail.format(e=e) for e in held)
    steps = "".join(f"\n    if (n % M->slaves[{e}].every == 0 && (status = slave_step_{e}(&M->slaves[{e}], M->S, t, "
                    f"M->slaves[{e}].interval, NULL, &call)) > 1) " + fail.format(e=e) for e in held)
    # a step-controlled run's macro step: every slave over h, its inputs' derivatives where given
    macro = "".join(f"\n    if ((status = slave_step_{e}(&M->slaves[{e}], M->S, t, h, M->slaves[{e}].rates, "
                    f"&call)) > 1) " + fail.format(e=e) for e in held)
    completed = "".join(f"\n    me_completed_{e}(t, M->x);" for e, block in enumerate(externals) if block.continuous)
    return f"""
static int engine_slave_outputs(Engine *M, long n) {{
    int status = 0, call = 0;
    (void)M; (void)n; (void)status; (void)call;{outputs}
    return 0;
}}
static int engine_slave_steps(Engine *M, long n, double t) {{
    int status = 0, call = 0;
    (void)M; (void)n; (void)t; (void)status; (void)call;{steps}
    return 0;
}}
static int engine_slave_macro_steps(Engine *M, double t, double h) {{
    int status = 0, call = 0;
    (void)M; (void)t; (void)h; (void)status; (void)call;{macro}
    return 0;
}}
static void engine_completed(Engine *M, double t) {{
    (void)M; (void)t;{completed}
}}
"""


def c_source(name: str, lowered: Lowered, held: list[str]) -> str:
    """The whole C file of a diagram called ``name``; ``held`` names the blocks whose hits
    depend on the run-time ``ev`` array, in its order."""
    plan = lowered.plan
    blocks = {lb.name: lb for lb in lowered.blocks}
    functions = [_block_functions(lb) for lb in lowered.blocks]
    functions += [model_functions(e, block) if block.continuous else slave_functions(e, block)
                  for e, block in enumerate(lowered.externals)]
    call = "    outputs_{0}(t, x, d, m, p, r, S, g);"
    constants = [call.format(blocks[t.name].index) for t in plan.constants if t.name in blocks]
    at_k = [loop for loop in lowered.loops if not loop.stage]
    at_stages = [loop for loop in lowered.loops if loop.stage]
    outputs = _sequence(lowered, plan.outputs, at_k, held, True)
    stage_outputs = _sequence(lowered, plan.minor, at_stages, held, False)
    derivatives = [f"    derivatives_{lb.index}(t, x, d, m, p, r, S, dx);" for lb in lowered.blocks
                   if lb.timing.continuous and lb.derivatives.reduced]
    derivatives += [f"    me_derivatives_{e}(t, x, S, dx);" for e, block in enumerate(lowered.externals)
                    if block.continuous and block.n_states]
    updates = [f"    if (n % ev[{held.index(t.name)}] == 0) update_{blocks[t.name].index}(t, x, d, p, r, S);"
               for t in plan.updates if t.name in blocks and blocks[t.name].has_update]
    tables, event_code = event_hooks(lowered)
    tableau = plan.tableau
    n = len(tableau.b)
    rows = ", ".join("{" + ", ".join(repr(float(a)) for a in list(row) + [0.0] * (n - len(row))) + "}"
                     for row in tableau.a)
    unpack = ("    double *d = M->d, *m = M->m, *r = M->r, *S = M->S, *g = M->g;\n    const double *p = M->p;\n"
              "    const long *ev = M->ev;\n    long f = CR_OK;\n"
              "    (void)d; (void)m; (void)r; (void)S; (void)g; (void)p; (void)ev; (void)f;")
    return f"""/* diagram {name}: generated by {GENERATOR}; {tableau.name} */
#include <math.h>
#include <stddef.h>
#ifndef M_PI
#define M_PI 3.14159265358979323846
#endif
#define NX {lowered.n_x}
#define ND {lowered.n_d}
#define NR {lowered.n_r}
#define NS {lowered.signals.size}
#define NG {len(lowered.guards)}
#define NM {lowered.n_m}
#define NZ {lowered.n_z}
#define DIM(n) ((n) > 0 ? (n) : 1)
{c_defines()}
#define CR_NX NX
#define CR_NZ NZ
#define CR_NS NS
#define CR_NH {len(lowered.held_signals)}
#define CR_NSTAGES {n}
{loop_maxima(lowered)}
{tables}
#include "cosim_runtime.h"
#include "cosim_handles.h"
#include "cosim_engine.h"

/* the tableau ({tableau.name}) */
static const double CR_A[CR_NSTAGES][CR_NSTAGES] = {{{rows}}};
static const double CR_B[CR_NSTAGES] = {{{", ".join(repr(float(b)) for b in tableau.b)}}};
static const double CR_C[CR_NSTAGES] = {{{", ".join(repr(float(c)) for c in tableau.c)}}};
/* the held signals: where one changed at t_k, the modes are decided anew */
static const int CR_HELD[DIM(CR_NH)] = {{{", ".join(map(str, lowered.held_signals)) or "0"}}};
{chr(10).join(functions)}
{loop_tables(lowered)}
/* the first guard that is not >= 0, else CR_OK */
static long engine_failed(const Engine *M) {{
    long i;
    for (i = 0; i < NG; i++) if (!(M->g[i] >= 0.0)) return i;
    return me_fail[0] >= 0 ? NG : CR_OK;  /* a model-exchange FMU's call failed: stop (the caller says which) */
}}

/* constant blocks, once before a run */
static long engine_constants(Engine *M) {{
    const double *x = M->x, t = 0.0;
{unpack}
{chr(10).join(constants)}
    return engine_failed(M);
}}

/* 1. outputs at communication point n, in evaluation order (held blocks at their hits), the loops solved */
static long engine_outputs(Engine *M, long n, double t) {{
    const double *x = M->x;
{unpack}
    (void)n; (void)x;
{chr(10).join(outputs)}
    return CR_OK;
}}

/* outputs at a Runge-Kutta stage (and at an event), the loops among them solved; then the guards */
static long cr_model_stage_outputs(Engine *M, double t, const double *x) {{
{unpack}
{chr(10).join(stage_outputs)}
    return engine_failed(M);
}}

/* 3. discrete updates at their hits */
static void engine_updates(Engine *M, long n, double t) {{
    const double *x = M->x;
{unpack}
    (void)n; (void)x;
{chr(10).join(updates)}
}}

static void cr_model_derivatives(Engine *M, double t, const double *x, double *dx) {{
{unpack}
    (void)dx;
{chr(10).join(derivatives)}
}}
{event_code}
{_slave_hooks(lowered.externals)}
#include "cosim_runtime.c"
#include "cosim_engine.c"
"""
