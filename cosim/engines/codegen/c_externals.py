"""The C of the blocks a compiled loop calls through an FMU's entry points (hybrid runs), over the
handle structs of ``runtime/cosim_handles.h`` (the Python side fills them: ``fmu.importing.slave``):
the co-simulation slaves' read and step, and the model-exchange FMUs' outputs, derivatives, event
indicators, event mode and completed steps, as ``FmuBlock`` makes those calls."""

from __future__ import annotations

from cosim.engines.codegen.lowering import ExternalBlock, c_reference

__all__ = ["model_functions", "slave_functions"]


def slave_functions(e: int, block: ExternalBlock) -> str:
    """Read the outputs of external block ``e``; set its inputs and step it over h (the call that
    failed in ``*call``: 1 set, 2 step, 12 the derivatives). Where ``rates`` gives the inputs'
    first and second derivatives (extrapolated), as ``FmuBlock`` sets them: as input derivatives
    where the handle has the call (first order, then second where any is nonzero), else the inputs
    set to the extrapolating polynomial's mean over the step, u + h/2 r1 + h^2/6 r2."""
    n_in, n_out = len(block.inputs), block.n_outputs
    read = (f"return get_reals(s->version, s->get_real, s->component, s->out_vr, s->n_out_vr, "
            f"S + {block.first_output}, {n_out});") if n_out else "return 0;"
    lines = [f"/* external block {e}: {block.name}, {n_in} inputs, {n_out} outputs */",
             f"static int slave_outputs_{e}(const Slave *s, double *S) {{", "    (void)s; (void)S;", f"    {read}", "}",
             f"static int slave_step_{e}(const Slave *s, const double *S, double t, double h, const double *rates, "
             "int *call) {",
             f"    double u[DIM({n_in})];", "    (void)S; (void)u; (void)rates;"]
    lines += [f"    u[{k}] = {c_reference(ref)};" for k, ref in enumerate(block.inputs)]
    if n_in:  # (without input derivatives: the polynomial's mean over the step, as FmuBlock words it)
        lines += ["    if (rates != NULL && s->set_derivatives == NULL) {", "        int k;",
                  f"        for (k = 0; k < {n_in}; k++)",
                  f"            u[k] = u[k] + h / 2 * rates[k] + h * h / 6 * rates[{n_in} + k];", "    }"]
        lines += ["    *call = 1;",
                  f"    {{ int status = set_reals(s->version, s->set_real, s->component, s->in_vr, s->n_in_vr, u, "
                  f"{n_in});",
                  "      if (status > 1) return status; }",
                  "    if (rates != NULL && s->set_derivatives != NULL) {",
                  f"        int order[{n_in}], k, status, second = 0;",
                  f"        for (k = 0; k < {n_in}; k++) {{ order[k] = 1; second |= rates[{n_in} + k] != 0.0; }}",
                  "        *call = 12;",
                  f"        status = s->set_derivatives(s->component, s->in_vr, {n_in}, order, rates);",
                  "        if (status > 1) return status;",
                  "        if (second) {",
                  f"            for (k = 0; k < {n_in}; k++) order[k] = 2;",
                  f"            status = s->set_derivatives(s->component, s->in_vr, {n_in}, order, rates + {n_in});",
                  "            if (status > 1) return status;",
                  "        }",
                  "    }"]
    lines += ["    *call = 2;",
              "    if (s->version == 3) {  /* an FMU that asks to terminate fails the step, as FmuBlock.update */",
              "        _Bool event = 0, terminate = 0, early = 0;",
              "        double last = t;",
              "        int status = ((fmi3_do_step)s->do_step)(s->component, t, h, 1, &event, &terminate, "
              "&early, &last);",
              "        return status <= 1 && terminate ? 3 : status;",
              "    }",
              "    return s->do_step(s->component, t, h, 1);", "}", ""]
    return "\n".join(lines)


def model_functions(e: int, block: ExternalBlock) -> str:
    """External block ``e``, a model-exchange FMU, through its Model handle (``me[e]``), as
    ``FmuBlock`` calls it: time, states and inputs set, then the outputs, the derivatives or the
    event indicators read; at a located event its event mode; after each step
    completedIntegratorStep and, where the FMU asks (or, without indicators, its time event is
    due), its event mode. A call that fails is noted in me_fail (which, call, status); from then
    on every call is skipped and ``failed`` stops the run."""
    n_in, n_out, n, first = len(block.inputs), block.n_outputs, block.n_states, block.first_state
    nz, located = block.n_indicators, block.n_indicators > 0
    inputs = "".join(f" u[{k}] = {c_reference(ref)};" for k, ref in enumerate(block.inputs))

    def call(text: str, code: int, give_up: str = "return;") -> str:
        return f"    status = {text}; if (status > 1) {{ me_failed({e}, {code}, status); {give_up} }}"

    def sync(give_up: str) -> str:  # time, states and inputs set, as FmuBlock._sync
        lines = [f"    const Model *s = &me[{e}];", f"    double u[DIM({n_in})];", "    int status;",
                 "    (void)S; (void)u;", f"    if (me == NULL || me_fail[0] >= 0) {give_up}",
                 f"   {inputs}" if n_in else "",
                 call("s->set_time(s->component, t)", 3, give_up),
                 call(f"s->set_states(s->component, x + {first}, {n})", 4, give_up) if n else "",
                 call(f"set_reals(s->version, s->set_real, s->component, s->in_vr, s->n_in_vr, u, {n_in})", 1,
                      give_up) if n_in else ""]
        return "\n".join(line for line in lines if line)

    read = call(f"get_reals(s->version, s->get_real, s->component, s->out_vr, s->n_out_vr, S + {block.first_output}, "
                f"{n_out})", 0) if n_out else ""
    derivatives = call(f"s->get_derivatives(s->component, dx + {first}, {n})", 5) if n else ""
    # the event mode, as FmuBlock._event: the discrete update until it settles, the states read back
    event_mode = "\n".join([
        call("s->enter_event_mode(s->component)", 7, "GIVE_UP"),
        "    do {",
        "    " + call("me_update_discrete(s, &info)", 8, "GIVE_UP"),
        "        changed |= info.valuesOfContinuousStatesChanged;",
        f"        if (info.terminateSimulation) {{ me_failed({e}, 8, 3); GIVE_UP }}",
        "    } while (info.newDiscreteStatesNeeded);",
        "    ((Model *)s)->next_event = info.nextEventTimeDefined ? info.nextEventTime : INFINITY;",
        call("s->enter_continuous_time_mode(s->component)", 9, "GIVE_UP"),
        (f"    if (changed) {{ status = s->get_states(s->component, x + {first}, {n}); "
         f"if (status > 1) {{ me_failed({e}, 10, status); GIVE_UP }} }}") if n else "    (void)changed;"])
    due = "enter" if located else "enter || t >= s->next_event - 1e-12 * fmax(1.0, fabs(t))"
    text = f"""/* external block {e}: {block.name}, a model-exchange FMU: {n} states, {n_in} inputs, {n_out} outputs,
   {nz} event indicators */
static void me_outputs_{e}(double t, const double *x, double *S) {{
{sync("return;")}
{read}
}}
static void me_derivatives_{e}(double t, const double *x, const double *S, double *dx) {{
{sync("return;")}
{derivatives}
    (void)dx;
}}
static void me_completed_{e}(double t, double *x) {{
    const Model *s = &me[{e}];
    fmi2_event_info info;
    int status, enter = 0, terminate = 0, changed = 0;
    if (me == NULL || me_fail[0] >= 0) return;
{call("s->set_time(s->component, t)", 3)}
{call(f"s->set_states(s->component, x + {first}, {n})", 4) if n else ""}
{call("me_completed_step(s, &enter, &terminate)", 6)}
    if (terminate) {{ me_failed({e}, 6, 3); return; }}
    if (!({due})) return;  /* (with indicators the master located its state and time events) */
{event_mode.replace("GIVE_UP", "return;")}
}}
"""
    if located:
        text += f"""static void me_indicators_{e}(double t, const double *x, const double *S, double *z) {{
{sync("return;")}
{call(f"s->get_event_indicators(s->component, z + {block.first_indicator}, {nz})", 11)}
}}
/* the event located at t: its event mode; an FMU keeps its modes inside (what changed shows in the signals) */
static int me_event_{e}(double t, double *x, const double *S) {{
    fmi2_event_info info;
    int changed = 0;
{sync("return 0;")}
{event_mode.replace("GIVE_UP", "return 0;")}
    return 0;
}}
"""
    return text
