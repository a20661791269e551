"""The C text of a diagram: the step of ``cosim.engines.step`` printed over the lowered block
equations (``lowering``), operation by operation as the interpreted engine performs it, so both
round alike.

Entry points of the library: ``cosim_run`` (communication points first..last, recording rows),
``cosim_run_slaves`` (the same with FMUs stepped or integrated inside the loop: ``c_externals``),
``cosim_constants`` (constant blocks, once before a run), and for a hybrid run under the Python
master ``cosim_outputs`` (outputs at t_k) and ``cosim_step`` (updates and one Runge-Kutta step).
"""

from __future__ import annotations

from cosim.engines.codegen.c_events import event_functions, event_locator, rk_step_text
from cosim.engines.codegen.c_externals import EXTERNAL_TYPES, model_functions, slave_functions
from cosim.engines.codegen.lowering import (
    CPrinter,
    ExternalBlock,
    Lowered,
    LoweredBlock,
    c_reference,
    print_assignments,
)
from cosim.engines.codegen.model import DIVERGED, EV, FAILURES, GENERATOR
from cosim.engines.step import StepPlan

EV_ROWS, EV_CAPACITY = f"evs[{EV['rows']}]", f"evs[{EV['capacity']}]"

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


def c_source(name: str, lowered: Lowered, held: list[str]) -> str:
    """The whole C file of a diagram called ``name``; ``held`` names the blocks whose hits
    depend on the run-time ``ev`` array, in its order."""
    plan = lowered.plan
    blocks = {lb.name: lb for lb in lowered.blocks}
    functions = [_block_functions(lb) for lb in lowered.blocks]
    functions += [model_functions(e, block) if block.continuous else slave_functions(e, block)
                  for e, block in enumerate(lowered.externals)]
    models = {block.name: e for e, block in enumerate(lowered.externals) if block.continuous}
    call = "    outputs_{0}(t, x, d, m, p, r, S, g);"
    constants = [call.format(blocks[t.name].index) for t in plan.constants if t.name in blocks]
    outputs = []
    for timing in plan.outputs:
        lb = blocks.get(timing.name)
        if timing.name in models:  # a model-exchange FMU, where the plan evaluates it
            outputs.append(f"    me_outputs_{models[timing.name]}(t, x, S);")
        if lb is None or timing.every == 0:
            continue
        line = call.format(lb.index)
        outputs.append(line if timing.continuous else f"    if ({_hit(lb, held)}) {line.strip()}")
    stage_outputs = [call.format(blocks[t.name].index) if t.name in blocks
                     else f"    me_outputs_{models[t.name]}(t, x, S);" for t in plan.minor
                     if t.name in blocks or t.name in models]
    derivatives = [f"    derivatives_{lb.index}(t, x, d, m, p, r, S, dx);" for lb in lowered.blocks
                   if lb.timing.continuous and lb.derivatives.reduced]
    derivatives += [f"    me_derivatives_{e}(t, x, S, dx);" for e, block in enumerate(lowered.externals)
                    if block.continuous and block.n_states]
    updates = [f"    if ({_hit(blocks[t.name], held)}) update_{blocks[t.name].index}(t, x, d, p, r, S);"
               for t in plan.updates if t.name in blocks and blocks[t.name].has_update]
    stop = "if ((*failure = failed(g)) >= 0) { *t_failure = ti; keep(kept, S, xs, d, g); return row; }"
    stages, advance = rk_step_text(plan, "        ", "h", stop)
    kernel_stages, kernel_advance = rk_step_text(plan, "    ", "h", stop)
    n_slaves = len(lowered.externals)
    text = f"""/* diagram {name}: generated by {GENERATOR}; {plan.tableau.name} */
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

{EXTERNAL_TYPES}
{chr(10).join(functions)}
/* 1. outputs at communication point n, in evaluation order (held blocks at their hits) */
static void outputs(long n, double t, const double *x, const double *d, const double *m, const double *p, double *r,
                    double *S, double *g, const long *ev) {{
    (void)n; (void)ev;
{chr(10).join(outputs)}
}}

/* outputs of the continuous blocks at a Runge-Kutta stage */
static void stage_outputs({_ARGS}, double *S, double *g) {{
    (void)t; (void)x; (void)d; (void)m; (void)p; (void)r; (void)S; (void)g;
{chr(10).join(stage_outputs)}
}}

/* 3. discrete updates at their hits */
static void updates(long n, double t, const double *x, double *d, const double *p, double *r, const double *S,
                    const long *ev) {{
    (void)n; (void)t; (void)x; (void)d; (void)p; (void)r; (void)S; (void)ev;
{chr(10).join(updates)}
}}

static void derivatives({_ARGS}, const double *S, double *dx) {{
    (void)t; (void)x; (void)d; (void)m; (void)p; (void)r; (void)S; (void)dx;
{chr(10).join(derivatives)}
}}

/* the first guard that is not >= 0, or -1 */
static long failed(const double *g) {{
    long i;
    (void)g;
    for (i = 0; i < NG; i++) if (!(g[i] >= 0.0)) return i;
    return me_fail[0] >= 0 ? NG : -1;  /* a model-exchange FMU's call failed: stop (the caller says which) */
}}

static int finite(const double *S, const double *x, const double *d) {{
    int i;
    for (i = 0; i < NS; i++) if (!isfinite(S[i])) return 0;
    for (i = 0; i < NX; i++) if (!isfinite(x[i])) return 0;
    for (i = 0; i < ND; i++) if (!isfinite(d[i])) return 0;
    return 1;
}}

/* where a run stopped: the signals, the states and the guards, for the message */
static void keep(double *kept, const double *S, const double *x, const double *d, const double *g) {{
    int i;
    for (i = 0; i < NS; i++) kept[i] = S[i];
    for (i = 0; i < NX; i++) kept[NS + i] = x[i];
    for (i = 0; i < ND; i++) kept[NS + NX + i] = d[i];
    for (i = 0; i < NG; i++) kept[NS + NX + ND + i] = g[i];
}}

/* constant blocks, once before a run (t = 0); -1 or the failed guard */
long cosim_constants(const double *d, const double *p, double *r, double *S, double *kept) {{
    double g[DIM(NG)], x[DIM(NX)], m[DIM(NM)] = {{0.0}}, t = 0.0;
    long failure;
    int i;
    NO_MODELS;
    for (i = 0; i < NG; i++) g[i] = 0.0;
    for (i = 0; i < NX; i++) x[i] = 0.0;
{chr(10).join(constants)}
    if ((failure = failed(g)) >= 0) keep(kept, S, x, d, g);
    return failure;
}}

"""
    n_stages = len(plan.weights)
    events = bool(lowered.n_z)
    if events:
        text += event_locator(lowered)
    text += _kernel_entries(plan, kernel_stages, kernel_advance, events)
    return text + _run_loop("cosim_run", "", "", "", "\n    NO_MODELS;", stages, advance, n_stages, events) + \
        (_slave_loop(lowered.externals, stages, advance, n_stages, events) if n_slaves else "")


def _kernel_entries(plan: StepPlan, stages: str, advance: str, events: bool) -> str:
    """cosim_outputs and cosim_step: a hybrid run's kernel (the Python master steps the other
    blocks and owns S, x and d); with located events the modes are settled at t = 0 in
    cosim_outputs and cosim_step is the locator's advance. Both return -1, a failed guard or an
    event failure, and keep the signals, states and guards where a guard failed."""
    settle = step = ""
    if events:
        settle = ("    if (n == 0) {\n"
                  "        if ((failure = failed(g)) >= 0) { keep(kept, S, x, d, g); return failure; }\n"
                  "        if ((failure = initialize(t, x, d, m, p, r, S, g, evs, log, &changed, &t_failure, "
                  "kept)) != -1) return failure;\n"
                  "        if (changed) outputs(n, t, x, d, m, p, r, S, g, ev);\n"
                  "    }\n")
        step = "    return advance(t, (n + 1) * h, x, d, m, p, r, S, g, evs, log, t_failure, kept);\n"
    else:
        step = f"{stages}\n{advance}\n    return -1;\n"
    return f"""
/* Kernel entry points for a hybrid run: outputs at point n, then updates and one step from t = n h */
long cosim_outputs(long n, double t, double *x, const double *d, const double *p, double *r, double *S,
                   const long *ev, double *kept, double *m, double *evs, double *log) {{
    double g[DIM(NG)], t_failure = t;
    long failure;
    int i, changed = 0;
    (void)m; (void)evs; (void)log; (void)changed; (void)t_failure;
    NO_MODELS;  /* model-exchange FMUs run in cosim_run_slaves only */
    for (i = 0; i < NG; i++) g[i] = 0.0;
    outputs(n, t, x, d, m, p, r, S, g, ev);
{settle}    if ((failure = failed(g)) >= 0) keep(kept, S, x, d, g);
    return failure;
}}

long cosim_step(long n, double t, double *x, double *d, const double *p, double *r, double *S, const long *ev,
                double h, double *kept, double *t_failure, double *m, double *evs, double *log) {{
    double xs[DIM(NX)], k[{len(plan.weights)}][DIM(NX)], g[DIM(NG)], ti;
    long row = -1, *failure = &row;
    int i;
    (void)ti; (void)xs; (void)k; (void)failure; (void)m; (void)evs; (void)log;
    NO_MODELS;
    for (i = 0; i < NG; i++) g[i] = 0.0;
    updates(n, t, x, d, p, r, S, ev);
{step}}}
"""


def _slave_loop(externals: list[ExternalBlock], stages: str, advance: str, n_stages: int, events: bool) -> str:
    fail = "{{ slave_failure[0] = {e}; slave_failure[1] = call; slave_failure[2] = status; *t_failure = t; " \
           "return row; }}"
    held = [e for e, block in enumerate(externals) if not block.continuous]
    outputs = "".join(f"\n        call = 0;\n        if (n % slaves[{e}].every == 0 && "
                      f"(status = slave_outputs_{e}(&slaves[{e}], S)) > 1) " + fail.format(e=e)
                      for e in held)
    steps = "".join(f"\n        if (n % slaves[{e}].every == 0 && "
                    f"(status = slave_step_{e}(&slaves[{e}], S, t, &call)) > 1) " + fail.format(e=e)
                    for e in held)
    completed = "".join(f"\n        me_completed_{e}((n + 1) * h, x);" for e, block in enumerate(externals)
                        if block.continuous)
    if completed:  # a failure there stops the run where the next outputs check it
        completed += "\n        if (me_fail[0] >= 0) { *t_failure = (n + 1) * h; return row; }"
    return _run_loop("cosim_run_slaves", ", const Slave *slaves, const Model *models, long *slave_failure", outputs,
                     steps, "\n    int status = 0, call = 0;\n    me = models;\n    me_fail = slave_failure;",
                     stages, advance, n_stages, events, completed)


def _run_loop(name: str, extra: str, before_outputs: str, before_stages: str, locals_: str, stages: str,
              advance: str, n_stages: int, events: bool, after_step: str = "") -> str:
    """cosim_run and, with external blocks, cosim_run_slaves: the same loop, where the external
    blocks are stepped through their Slave handles as the master steps them. With located
    events (``events``) the modes are settled at t = 0 and each step is the locator's
    ``advance``; the loop returns at the top of a step when the event log is half full
    (failure ``FAILURES["log_full"]``, evs[EV["resume"]] the step to go on from, with a larger log)."""
    if events:
        grow = (f"\n        if ({EV_ROWS} * 2 > {EV_CAPACITY}) {{ evs[{EV['resume']}] = n; "
                f"*failure = {FAILURES['log_full']}; return row; }}")
        settle = ("\n        if (n == 0) {\n"
                  "            if ((*failure = failed(g)) >= 0) "
                  "{ *t_failure = t; keep(kept, S, x, d, g); return row; }\n"
                  "            if ((f = initialize(t, x, d, m, p, r, S, g, evs, log, &changed, t_failure, kept)) "
                  "!= -1) "
                  "{ *failure = f; return row; }\n"
                  "            if (changed) outputs(n, t, x, d, m, p, r, S, g, ev);\n"
                  "        }")
        step = ("        if ((f = advance(t, (n + 1) * h, x, d, m, p, r, S, g, evs, log, t_failure, kept)) != -1) "
                "{ *failure = f; return row; }")
        locals_ += "\n    long f;\n    int changed = 0;\n    (void)xs; (void)k;"
    else:
        grow = settle = ""
        step = stages + "\n" + advance
    return f"""
/* Communication points first..last of 0..steps, from x and d (advanced in place) and S (the
   signals, kept by the caller between calls). rows: the signals S[record[j]] at t_k = k h for
   k a multiple of every, and the last; returns the rows written so far, from row.
   failure: -1, {DIVERGED} (a value not finite at t_failure), the guard that failed there, or an
   event failure (cosim.engines.codegen.c_events.FAILURES). m: the modes, evs and log: the event
   locator's state and log. */
long {name}(double *x, double *d, const double *p, const long *ev, double *r, long first, long last, long steps,
               double h,
               long every, const long *record, long n_record, double *rows, long row, double *S, long *failure,
               double *t_failure, double *kept, double *m, double *evs, double *log{extra}) {{
    double xs[DIM(NX)], k[{n_stages}][DIM(NX)], g[DIM(NG)];
    long n, j;
    int i;{locals_}
    (void)m; (void)evs; (void)log;
    *failure = -1;
    for (i = 0; i < NG; i++) g[i] = 0.0;
    for (n = first; n <= last; n++) {{
        double t = n * h, ti;
        (void)ti;{grow}{before_outputs}
        outputs(n, t, x, d, m, p, r, S, g, ev);{settle}
        if ((*failure = failed(g)) >= 0) {{ *t_failure = t; keep(kept, S, x, d, g); return row; }}
        if (!finite(S, x, d)) {{ *failure = {DIVERGED}; *t_failure = t; keep(kept, S, x, d, g); return row; }}
        if (n % every == 0 || n == steps) {{
            for (j = 0; j < n_record; j++) rows[row * n_record + j] = S[record[j]];
            row++;
        }}
        if (n == steps) break;
        updates(n, t, x, d, p, r, S, ev);{before_stages}
{step}{after_step}
    }}
    return row;
}}
"""
