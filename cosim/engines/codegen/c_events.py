"""A diagram's located events as the C runtime's model functions (``runtime/cosim_runtime.c``
locates them, iterates the modes and applies the Zeno rule): each symbolic block's indicator and
mode functions, the table of event units, and the runtime's ``cr_model_`` hooks for them.

Event units are the symbolic blocks with modes and the external ones with event indicators
(model-exchange FMUs, ``me_*`` functions of ``c_externals``), which keep their modes inside:
"opaque" (no modes in the table), as ``EventLocator`` handles them.
"""

from __future__ import annotations

from cosim.engines.codegen.event_state import log_width
from cosim.engines.codegen.lowering import (
    CPrinter,
    Lowered,
    LoweredBlock,
    c_reference,
    print_assignments,
    print_branched,
)

__all__ = ["event_functions", "event_hooks"]


_ARGS = "double t, const double *x, const double *d, const double *m, const double *p, double *r"


def _assign(assignments, lb: LoweredBlock, temporary: str, target: str) -> list[str]:
    render = {symbol: c_reference(ref) for symbol, ref in lb.refs.items()}
    return print_assignments(assignments, CPrinter, render, temporary, "    const double {} = {};", "    {} = {};",
                             target)


def event_functions(lb: LoweredBlock) -> str:
    """indicators_i (into z) and on_event_i (the modes' updates; where they changed, the new
    modes and the states' resets written; returns whether they changed) of one block."""
    i, ev = lb.index, lb.events
    render = {symbol: c_reference(ref) for symbol, ref in lb.refs.items()}
    indicators = print_branched(ev.indicators, CPrinter, render, "ztmp{}", "z[{}]")
    text = (f"static void indicators_{i}({_ARGS}, const double *S, double *z) {{\n"
            "    (void)t; (void)x; (void)d; (void)m; (void)p; (void)r; (void)S;\n"
            + "\n".join(indicators) + "\n}\n")
    body = print_branched(ev.modes, CPrinter, render, "mtmp{}", "mn[{}]")
    body += [f"    for (k = 0; k < {ev.n_modes}; k++) if (mn[k] != m[{ev.first_mode} + k]) changed = 1;",
             f"    if (changed) for (k = 0; k < {ev.n_modes}; k++) m[{ev.first_mode} + k] = mn[k];"]
    if ev.resets is not None:  # from the states before and the new modes (a joint left at rest)
        body += ["    {"] + ["    " + line for line in _assign(ev.resets, lb, "xtmp{}", "xn[{}]")]
        body += [f"        for (k = 0; k < {lb.n_states}; k++) if (xn[k] != x[{lb.first_state} + k]) reset = 1;",
                 f"        if (reset) for (k = 0; k < {lb.n_states}; k++) x[{lb.first_state} + k] = xn[k];", "    }"]
    text += (f"/* block {i}'s modes updated, its states reset: 1 where its modes changed, 2 where only its states */\n"
             f"static int on_event_{i}(double t, double *x, const double *d, double *m, const double *p, double *r, "
             "const double *S) {\n"
             f"    double mn[{ev.n_modes}], xn[DIM({lb.n_states})];\n    int k, changed = 0, reset = 0;\n"
             "    (void)t; (void)x; (void)d; (void)p; (void)r; (void)S; (void)xn;\n" + "\n".join(body)
             + "\n    return changed ? 1 : reset ? 2 : 0;\n}\n")
    return text


def _table(values) -> str:
    values = [str(v) for v in values]
    return "{" + ", ".join(values or ["0"]) + "}"


def event_hooks(lowered: Lowered) -> tuple[str, str]:
    """(the unit macros and tables, for before the runtime's header is used; the ``cr_model_``
    event hooks)."""
    units = lowered.event_units()
    external = {id(block): e for e, block in enumerate(lowered.externals)}
    symbolic = [isinstance(unit, LoweredBlock) for unit in units]
    n_modes = [unit.events.n_modes if is_symbolic else 0 for unit, is_symbolic in zip(units, symbolic)]
    tables = f"""#define CR_NB {len(units)}
#define CR_MAXM {max(n_modes or [1]) or 1}
#define CR_LOGW {log_width(n_modes)}
static const int CR_UNIT_M[DIM(CR_NB)] = {_table(unit.events.first_mode if is_symbolic else lowered.n_m
                                                  for unit, is_symbolic in zip(units, symbolic))};
static const int CR_UNIT_NM[DIM(CR_NB)] = {_table(n_modes)};
static const int CR_UNIT_Z[CR_NB + 1] = {_table([*(unit.events.first_indicator if is_symbolic else unit.first_indicator
                                                   for unit, is_symbolic in zip(units, symbolic)), lowered.n_z])};
static const int CR_UNIT_X[DIM(CR_NB)] = {_table(unit.first_state for unit in units)};
static const int CR_UNIT_NX[DIM(CR_NB)] = {_table(unit.n_states for unit in units)};
"""
    dispatch = "\n".join(f"    case {b}: return on_event_{unit.index}(t, x, M->d, M->m, M->p, M->r, M->S);"
                         if is_symbolic else f"    case {b}: return me_event_{external[id(unit)]}(t, x, M->S);"
                         for b, (unit, is_symbolic) in enumerate(zip(units, symbolic)))
    indicators = "\n".join(f"    indicators_{unit.index}(t, x, M->d, M->m, M->p, M->r, M->S, z);" if is_symbolic
                           else f"    me_indicators_{external[id(unit)]}(t, x, M->S, z);"
                           for unit, is_symbolic in zip(units, symbolic))
    timed = "\n".join(f"    if (me != NULL && me[{external[id(unit)]}].next_event < te) "
                      f"{{ te = me[{external[id(unit)]}].next_event; *unit = {b}; }}"
                      for b, (unit, is_symbolic) in enumerate(zip(units, symbolic)) if not is_symbolic)
    hooks = f"""
static void cr_model_indicators(Engine *M, double t, const double *x, double *z) {{
    (void)M; (void)t; (void)x; (void)z;
{indicators}
}}

/* unit b's modes updated at t (opaque units: their event mode); whether they changed */
static int cr_model_event(Engine *M, int unit, double t, double *x) {{
    (void)M; (void)t; (void)x;
    switch (unit) {{
{dispatch}
    }}
    return 0;
}}

/* the earliest time event of the units that ask for them (an FMU's next event time), its unit in *unit */
static double cr_model_time_event(Engine *M, double after, int *unit) {{
    double te = INFINITY;
    (void)M; (void)after;  /* (the caller takes the FMUs' next events only where they lie after it) */
    *unit = -1;
{timed}
    return te;
}}

static void cr_model_pass_begin(Engine *M, double t, const double *x) {{ (void)M; (void)t; (void)x; }}
static double *cr_model_modes(Engine *M) {{ return M->m; }}
static const double *cr_model_signals(Engine *M) {{ return M->S; }}
static void cr_model_held(Engine *M, double *h) {{
    int i;
    for (i = 0; i < CR_NH; i++) h[i] = M->S[CR_HELD[i]];
}}
"""
    return tables, hooks
