"""Located events in C: the blocks' indicator and mode functions and the event locator of
``cosim.engines.events.EventLocator``, operation for operation (the same sub-steps, the same
Illinois iteration, the same event iteration, the same Zeno rule), so that the compiled engine
locates the same events at the same times as the interpreted one and gives the same numbers.

What the locator keeps between calls lives in ``evs`` (doubles; the ``model.EV`` offsets, then
each event block's last switching time, the indicators where the last step ended and whether
they are set) and the event log in ``log`` (rows of ``model.log_width``
doubles: t, event block, cause, the block's modes before, after). Causes: a bit mask of the
block's crossing indicators (>= 0), or one of ``model.CAUSES``; failures: ``model.FAILURES``.
"""

from __future__ import annotations

from cosim.engines.codegen.lowering import CPrinter, Lowered, LoweredBlock, c_reference, print_assignments
from cosim.engines.codegen.model import EV, EV_HEADER, FAILURES, log_width
from cosim.engines.events import LEAVE, MAX_EVENTS, MAX_ITERATIONS, ZENO, ZENO_EVENTS
from cosim.engines.step import StepPlan

__all__ = ["event_functions", "event_locator", "rk_step_text"]


_ARGS = "double t, const double *x, const double *d, const double *m, const double *p, double *r"


def _assign(assignments, lb: LoweredBlock, temporary: str, target: str) -> list[str]:
    render = {symbol: c_reference(ref) for symbol, ref in lb.refs.items()}
    return print_assignments(assignments, CPrinter, render, temporary, "    const double {} = {};", "    {} = {};",
                             target)


def event_functions(lb: LoweredBlock) -> str:
    """indicators_i (into z) and on_event_i (the modes' updates; where they changed, the new
    modes and the states' resets written; returns whether they changed) of one block."""
    i, ev = lb.index, lb.events
    text = (f"static void indicators_{i}({_ARGS}, const double *S, double *z) {{\n"
            "    (void)t; (void)x; (void)d; (void)m; (void)p; (void)r; (void)S;\n"
            + "\n".join(_assign(ev.indicators, lb, "ztmp{}", "z[{}]")) + "\n}\n")
    body = _assign(ev.modes, lb, "mtmp{}", "mn[{}]")
    body += [f"    for (k = 0; k < {ev.n_modes}; k++) if (mn[k] != m[{ev.first_mode} + k]) changed = 1;",
             "    if (!changed) return 0;",
             f"    for (k = 0; k < {ev.n_modes}; k++) m[{ev.first_mode} + k] = mn[k];"]
    if ev.resets is not None:  # from the states before and the new modes
        body += _assign(ev.resets, lb, "xtmp{}", "xn[{}]")
        body += [f"    for (k = 0; k < {lb.n_states}; k++) x[{lb.first_state} + k] = xn[k];"]
    text += (f"static int on_event_{i}(double t, double *x, const double *d, double *m, const double *p, double *r, "
             "const double *S) {\n"
             f"    double mn[{ev.n_modes}], xn[DIM({lb.n_states})];\n    int k, changed = 0;\n"
             "    (void)t; (void)x; (void)d; (void)p; (void)r; (void)S; (void)xn;\n" + "\n".join(body)
             + "\n    return 1;\n}\n")
    return text


def rk_step_text(plan: StepPlan, indent: str, step: str, failed: str) -> tuple[str, str]:
    """One Runge-Kutta step of x over ``step`` (a C expression) as C: stage 0's derivatives and
    the stages after it, each stopping with ``failed`` where a guard fails; and the final update.
    The run loop (``c_source``) and the locator's sub-step print the same step."""
    stages = [f"{indent}derivatives(t, x, d, m, p, r, S, k[0]);"]
    for stage in plan.stages[1:]:
        increments = "".join(f" xs[i] += ({step} * {a!r}) * k[{j}][i];" for j, a in stage.increments)
        stages.append(
            f"{indent}for (i = 0; i < NX; i++) {{ xs[i] = x[i];{increments} }}\n"
            f"{indent}ti = t + {stage.c!r} * {step};\n"
            f"{indent}stage_outputs(ti, xs, d, m, p, r, S, g);\n"
            f"{indent}{failed}\n"
            f"{indent}derivatives(ti, xs, d, m, p, r, S, k[{stage.index}]);")
    advance = "".join(f" x[i] += ({step} * {b!r}) * k[{j}][i];" for j, b in enumerate(plan.weights))
    return "\n".join(stages), f"{indent}for (i = 0; i < NX; i++) {{{advance} }}"


def _substep(plan: StepPlan) -> str:
    """One Runge-Kutta step of x from t over dt (Master.substep)."""
    stages, advance = rk_step_text(plan, "    ", "dt", "if ((f = failed(g)) >= 0) "
                                                       "{ *t_failure = ti; keep(kept, S, xs, d, g); return f; }")
    return f"""
static long substep(double t, double dt, double *x, const double *d, const double *m, const double *p, double *r,
                    double *S, double *g, int ready, double *t_failure, double *kept) {{
    double xs[DIM(NX)], k[{len(plan.weights)}][DIM(NX)], ti;
    long f;
    int i;
    (void)ti; (void)xs;
    if (!ready) {{
        stage_outputs(t, x, d, m, p, r, S, g);
        if ((f = failed(g)) >= 0) {{ *t_failure = t; keep(kept, S, x, d, g); return f; }}
    }}
{stages}
{advance}
    return -1;
}}
"""


def event_locator(lowered: Lowered) -> str:
    """The event blocks' tables and dispatch, and substep, state_at, locate, handle,
    initialize and advance. Event blocks are the symbolic blocks with modes and the external
    ones with event indicators (model-exchange FMUs, ``me_*`` functions of ``c_source``), which
    keep their modes inside: "opaque" (EB_NM 0), as ``EventLocator`` handles them."""
    units = lowered.event_units()
    external = {id(block): e for e, block in enumerate(lowered.externals)}
    symbolic = [isinstance(unit, LoweredBlock) for unit in units]
    n_modes = [unit.events.n_modes if is_symbolic else 0 for unit, is_symbolic in zip(units, symbolic)]
    table = ", ".join
    dispatch = "\n".join(f"    case {b}: return on_event_{unit.index}(t, x, d, m, p, r, S);" if is_symbolic else
                         f"    case {b}: return me_event_{external[id(unit)]}(t, x, S);"
                         for b, (unit, is_symbolic) in enumerate(zip(units, symbolic)))
    indicators = "\n".join(f"    indicators_{unit.index}(t, x, d, m, p, r, S, z);" if is_symbolic else
                           f"    me_indicators_{external[id(unit)]}(t, x, S, z);"
                           for unit, is_symbolic in zip(units, symbolic))
    timed = "\n".join(f"    if (me != NULL && me[{external[id(unit)]}].next_event < te) "
                      f"{{ te = me[{external[id(unit)]}].next_event; *b = {b}; }}"
                      for b, (unit, is_symbolic) in enumerate(zip(units, symbolic)) if not is_symbolic)
    ev = {name: f"evs[{k}]" for name, k in EV.items()}
    return f"""
#define NB {len(units)}
#define MAXM {max(n_modes)}
#define LOGW {log_width(n_modes)}
#define TOL {ev["tolerance"]}
static const int EB_M[NB] = {{{table(str(unit.events.first_mode if is_symbolic else lowered.n_m)
                                     for unit, is_symbolic in zip(units, symbolic))}}};
static const int EB_NM[NB] = {{{table(str(n) for n in n_modes)}}};
static const int EB_Z[NB + 1] = {{{table(str(unit.events.first_indicator if is_symbolic else unit.first_indicator)
                                         for unit, is_symbolic in zip(units, symbolic))}, NZ}};
static const int EB_X[NB] = {{{table(str(unit.first_state) for unit in units)}}};
static const int EB_NX[NB] = {{{table(str(unit.n_states) for unit in units)}}};

static void indicators(double t, const double *x, const double *d, const double *m, const double *p, double *r,
                       const double *S, double *z) {{
    (void)t; (void)x; (void)d; (void)m; (void)p; (void)r; (void)S; (void)z;
{indicators}
}}

/* the earliest time event of the blocks that ask for them (an FMU's next event time), its block in *b */
static double time_event(int *b) {{
    double te = INFINITY;
    *b = -1;
{timed}
    return te;
}}

static int on_event(int b, double t, double *x, const double *d, double *m, const double *p, double *r,
                    const double *S) {{
    (void)t; (void)x; (void)d; (void)m; (void)p; (void)r; (void)S;
    switch (b) {{
{dispatch}
    }}
    return 0;
}}
{_substep(lowered.plan)}
/* x from start at t0 advanced to t (one sub-step), the stage outputs and the indicators there */
static long state_at(const double *start, double t0, double t, int fresh, double *x, const double *d,
                     const double *m, const double *p, double *r, double *S, double *g, double *z,
                     double *t_failure, double *kept) {{
    long f;
    int i;
    for (i = 0; i < NX; i++) x[i] = start[i];
    if (t > t0 && (f = substep(t0, t - t0, x, d, m, p, r, S, g, fresh, t_failure, kept)) >= 0) return f;
    stage_outputs(t, x, d, m, p, r, S, g);
    if ((f = failed(g)) >= 0) {{ *t_failure = t; keep(kept, S, x, d, g); return f; }}
    indicators(t, x, d, m, p, r, S, z);
    return -1;
}}

static int block_of(int i) {{
    int b = 0;
    while (i >= EB_Z[b + 1]) b++;
    return b;
}}

static void log_row(double *evs, double *log, long at, double t, int b, double cause, const double *before,
                    const double *after) {{
    long rows = (long){ev["rows"]}, j;
    int k;
    if (rows < (long){ev["capacity"]}) {{
        for (j = rows; j > at; j--) for (k = 0; k < LOGW; k++) log[j * LOGW + k] = log[(j - 1) * LOGW + k];
        log[at * LOGW] = t; log[at * LOGW + 1] = b; log[at * LOGW + 2] = cause;
        for (k = 0; k < MAXM; k++) {{
            log[at * LOGW + 3 + k] = k < EB_NM[b] ? before[k] : 0.0;
            log[at * LOGW + 3 + MAXM + k] = k < EB_NM[b] ? after[k] : 0.0;
        }}
    }}
    {ev["rows"]} = rows + 1;
}}

/* the event at t caused by event block who (-1: none): every block's on_event, the stage
   outputs again, and again while modes changed; *switched: whether any did */
static long handle(double t, int who, double cause, double *x, const double *d, double *m, const double *p,
                   double *r, double *S, double *g, double *evs, double *log, int *switched, int *first_switched,
                   double *t_failure, double *kept) {{
    double seen[NB][{MAX_ITERATIONS} + 1][DIM(MAXM)], signals[DIM(NS)];
    int n_seen[NB], b, j, k, it, changed, same, logged_who = 0, only_modes = who < 0, opaque = 0;
    double before[DIM(NX)], trigger = cause;
    long first = (long){ev["rows"]}, f;
    *switched = 0;
    *first_switched = -1;
    for (b = 0; b < NB; b++) {{
        n_seen[b] = 1;
        for (k = 0; k < EB_NM[b]; k++) seen[b][0][k] = m[EB_M[b] + k];
        opaque = opaque || (!only_modes && EB_NM[b] == 0);
    }}
    /* blocks that keep their modes inside (FMUs): what they changed shows in the signals, which the
       others must see at this event too: iterate while the signals change */
    if (opaque) for (k = 0; k < NS; k++) signals[k] = S[k];
    for (it = 0; it < {MAX_ITERATIONS}; it++) {{
        changed = 0;
        for (b = 0; b < NB; b++) {{
            const double *old = seen[b][n_seen[b] - 1];
            if (only_modes && EB_NM[b] == 0) continue;  /* the start and a leave-zero look: the blocks with modes */
            for (k = 0; k < EB_NX[b]; k++) before[k] = x[EB_X[b] + k];
            if (!on_event(b, t, x, d, m, p, r, S)) continue;
            for (j = 0; j < n_seen[b]; j++) {{  /* back to modes it had at this event: it keeps its last */
                for (same = 1, k = 0; k < EB_NM[b]; k++) same = same && m[EB_M[b] + k] == seen[b][j][k];
                if (same) break;
            }}
            if (j < n_seen[b]) {{
                for (k = 0; k < EB_NM[b]; k++) m[EB_M[b] + k] = old[k];
                for (k = 0; k < EB_NX[b]; k++) x[EB_X[b] + k] = before[k];
                continue;
            }}
            changed = 1;
            if (!*switched) *first_switched = b;
            *switched = 1;
            for (k = 0; k < EB_NM[b]; k++) seen[b][n_seen[b]][k] = m[EB_M[b] + k];
            n_seen[b]++;
            log_row(evs, log, (long){ev["rows"]}, t, b, cause, seen[b][n_seen[b] - 2], seen[b][n_seen[b] - 1]);
            if (b == who) logged_who = 1;
        }}
        stage_outputs(t, x, d, m, p, r, S, g);
        if ((f = failed(g)) >= 0) {{ *t_failure = t; keep(kept, S, x, d, g); return f; }}
        if (opaque) for (k = 0; k < NS; k++) {{
            if (!(S[k] == signals[k] || (isnan(S[k]) && isnan(signals[k])))) changed = 1;
            signals[k] = S[k];
        }}
        if (!changed) break;
        cause = -2;
    }}
    if (it == {MAX_ITERATIONS}) {{
        {ev["t"]} = t;
        *t_failure = t;
        return {FAILURES["unsettled"]};
    }}
    if (who >= 0 && !logged_who) log_row(evs, log, first, t, who, trigger, m + EB_M[who], m + EB_M[who]);
    return -1;
}}

/* the modes settled at the start; whether any changed */
static long initialize(double t, double *x, const double *d, double *m, const double *p, double *r, double *S,
                       double *g, double *evs, double *log, int *changed, double *t_failure, double *kept) {{
    int first;
    long f = handle(t, -1, -1.0, x, d, m, p, r, S, g, evs, log, changed, &first, t_failure, kept);
    if (f == -1) {{
        indicators(t, x, d, m, p, r, S, evs + {EV_HEADER} + NB);
        evs[{EV_HEADER} + NB + NZ] = 1.0;
        if (*changed) {ev["times"]} += 1;
    }}
    return f;
}}

/* the earliest crossing in (t0, t1] of the crossings cross[0..n) */
static long locate(const double *start, double t0, double t1, const double *z0, const double *z1, const int *cross,
                   int n, double *x, const double *d, const double *m, const double *p, double *r, double *S,
                   double *g, const double *evs, double *earliest, double *t_failure, double *kept) {{
    double zs[DIM(NZ)], lo, hi, g_lo, g_hi, tt, gv;
    int c, i, it, side;
    long f;
    *earliest = t1;
    for (c = 0; c < n; c++) {{
        i = cross[c];
        lo = t0; hi = *earliest; g_lo = z0[i]; side = 0;
        if (hi == t1) g_hi = z1[i];
        else {{
            if ((f = state_at(start, t0, hi, 0, x, d, m, p, r, S, g, zs, t_failure, kept)) >= 0) return f;
            g_hi = zs[i];
        }}
        if ((g_hi > 0) == (g_lo > 0)) continue;  /* it crosses after the earliest one found */
        for (it = 0; it < 200; it++) {{
            if (hi - lo <= TOL) break;
            tt = g_hi != g_lo ? hi - g_hi * (hi - lo) / (g_hi - g_lo) : 0.5 * (lo + hi);
            if (!(lo < tt && tt < hi)) tt = 0.5 * (lo + hi);
            if ((f = state_at(start, t0, tt, 0, x, d, m, p, r, S, g, zs, t_failure, kept)) >= 0) return f;
            gv = zs[i];
            if ((gv > 0) == (g_lo > 0)) {{
                lo = tt; g_lo = gv;
                if (side == -1) g_hi = g_hi / 2;  /* Illinois: the stale end halved */
                side = -1;
            }} else {{
                hi = tt; g_hi = gv;
                if (side == 1) g_lo = g_lo / 2;
                side = 1;
            }}
        }}
        *earliest = hi;
    }}
    return -1;
}}

/* the event at t_event (x there, its stage outputs evaluated), counted; events that accumulate stop the run */
static long event(double t_event, int who, double what, long *count, double since, double *x, const double *d,
                  double *m, const double *p, double *r, double *S, double *g, double *evs, double *log,
                  double *t_failure, double *kept) {{
    double previous, *close = evs + {EV_HEADER} + NB + NZ + 1;
    int switched, first, left = who < 0;
    long f;
    if ((f = handle(t_event, who, what, x, d, m, p, r, S, g, evs, log, &switched, &first, t_failure, kept)) != -1)
        return f;
    if (who < 0) {{  /* an indicator left zero: an event where a mode changed, caused by the first that did */
        if (!switched) return -1;
        who = first;
    }} else if (EB_NM[who] == 0) switched = 1;  /* its row has no modes: switched, as EventLocator counts it */
    previous = evs[{EV_HEADER} + who];
    {ev["times"]} += 1;
    (*count)++;
    if (switched) evs[{EV_HEADER} + who] = t_event;
    if (switched && !left && what != -4.0)  /* consecutive close switches of this block (a time event: asked for) */
        close[who] = !isnan(previous) && t_event - previous < {ZENO} * TOL ? close[who] + 1 : 0;
    if (*count > {MAX_EVENTS} || close[who] >= {ZENO_EVENTS}) {{
        {ev["who"]} = who; {ev["t"]} = t_event; {ev["previous"]} = previous; {ev["count"]} = *count;
        {ev["what"]} = what; {ev["since"]} = since;
        *t_failure = t_event;
        return {FAILURES["zeno"]};
    }}
    return -1;
}}

/* the crossings from z0 to z1 (sign changed, z0 not zero, z1 finite), into cross; how many */
static int crossings(const double *z0, const double *z1, int *cross) {{
    int n = 0, i;
    for (i = 0; i < NZ; i++) if ((z0[i] > 0) != (z1[i] > 0) && z0[i] != 0.0 && isfinite(z1[i])) cross[n++] = i;
    return n;
}}

/* the block of the first crossing, and its crossing indicators as a bit mask */
static double what_crossed(const int *cross, int n, int *who) {{
    double what = 0.0;
    int i;
    *who = block_of(cross[0]);
    for (i = 0; i < n; i++) if (block_of(cross[i]) == *who) what += ldexp(1.0, cross[i] - EB_Z[*who]);
    return what;
}}

/* x from t to the communication point t_next, every event on the way located and handled */
static long advance_events(double t, double t_next, double *x, const double *d, double *m, const double *p,
                           double *r, double *S, double *g, double *evs, double *log, double *t_failure,
                           double *kept) {{
    double start[DIM(NX)], z0[DIM(NZ)], z1[DIM(NZ)], later[DIM(NZ)], t0 = t, t_event, t_leave, what, te;
    double *z_end = evs + {EV_HEADER} + NB;
    int cross[DIM(NZ)], n_cross, fresh = 1, zero, leaving, who, timed, i;
    long f, count = 0;
    for (i = 0; i < NX; i++) start[i] = x[i];
    indicators(t0, x, d, m, p, r, S, z0);
    if (z_end[NZ] != 0.0 && (n_cross = crossings(z_end, z0, cross)) > 0) {{  /* held inputs changed at t */
        what = what_crossed(cross, n_cross, &who);
        if ((f = event(t0, who, what, &count, t, x, d, m, p, r, S, g, evs, log, t_failure, kept)) != -1) return f;
        for (i = 0; i < NX; i++) start[i] = x[i];
        indicators(t0, x, d, m, p, r, S, z0);
    }}
    for (;;) {{
        for (zero = 0, i = 0; i < NZ; i++) zero = zero || z0[i] == 0.0;
        if (zero) {{  /* the sign it takes, LEAVE tolerances on */
            t_leave = t0 + {LEAVE} * TOL;
            if (t_next < t_leave) t_leave = t_next;
            if ((f = state_at(start, t0, t_leave, fresh, x, d, m, p, r, S, g, later, t_failure, kept)) >= 0) return f;
            fresh = 0;
            for (leaving = 0, i = 0; i < NZ; i++)
                leaving = leaving || (EB_NM[block_of(i)] > 0 && z0[i] == 0.0 && later[i] != 0.0);
            if (leaving) {{  /* the modes follow that sign */
                if ((f = event(t_leave, -1, -3.0, &count, t, x, d, m, p, r, S, g, evs, log, t_failure, kept)) != -1)
                    return f;
                if (t_leave >= t_next) return -1;
                for (i = 0; i < NX; i++) start[i] = x[i];
                t0 = t_leave;
                indicators(t0, x, d, m, p, r, S, z0);
                continue;
            }}
            for (i = 0; i < NZ; i++) if (z0[i] == 0.0) z0[i] = later[i];
        }}
        if ((f = state_at(start, t0, t_next, fresh, x, d, m, p, r, S, g, z1, t_failure, kept)) >= 0) return f;
        fresh = 0;
        te = time_event(&timed);
        n_cross = crossings(z0, z1, cross);
        if (!n_cross && !(t0 < te && te <= t_next)) return -1;
        t_event = t_next;
        if (n_cross && (f = locate(start, t0, t_next, z0, z1, cross, n_cross, x, d, m, p, r, S, g, evs, &t_event,
                                   t_failure, kept)) >= 0) return f;
        if (t0 < te && te <= t_event) t_event = te;  /* stepped onto exactly */
        if ((f = state_at(start, t0, t_event, 0, x, d, m, p, r, S, g, later, t_failure, kept)) >= 0) return f;
        if (t_event == te) {{ who = timed; what = -4.0; }}
        else what = what_crossed(cross, n_cross, &who);
        if ((f = event(t_event, who, what, &count, t, x, d, m, p, r, S, g, evs, log, t_failure, kept)) != -1) return f;
        if (t_event >= t_next) return -1;
        for (i = 0; i < NX; i++) start[i] = x[i];
        t0 = t_event;
        indicators(t0, x, d, m, p, r, S, z0);
    }}
}}

/* advance_events, then the indicators where the step ended (for the next step's start) */
static long advance(double t, double t_next, double *x, const double *d, double *m, const double *p, double *r,
                    double *S, double *g, double *evs, double *log, double *t_failure, double *kept) {{
    double *z_end = evs + {EV_HEADER} + NB;
    long f = advance_events(t, t_next, x, d, m, p, r, S, g, evs, log, t_failure, kept);
    if (f == -1) {{
        indicators(t_next, x, d, m, p, r, S, z_end);
        z_end[NZ] = 1.0;
    }}
    return f;
}}
"""
