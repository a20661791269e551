"""Sampled blocks (a digital controller, ``ZeroOrderHold``, ``UnitDelay``, any block given
``sample_time: P``) exported as a co-simulation FMU that runs them at their period.

The FMU is the discrete-time system the master runs: at each hit t_m = m P its outputs are
y_m = g(t_m, x_m, u) from the inputs set now (they feed through, as the model structure says) and
its state steps to x_{m+1} = f(t_m, x_m, u) (the block's ``updates``, or forward Euler over P on
its rates for a continuous block run sampled, ``Block.update``); between hits the outputs hold.
``fmi2GetReal`` at a hit gives g from the inputs set last; ``doStep(t, h)`` takes every hit in
[t, t + h) (the inputs set before it; hits inside a longer step see them held) and leaves the
outputs held. Any communication step works; steps of P (``DefaultExperiment stepSize``, FMI 3.0
``fixedInternalStepSize``) sample exactly where the master's hits are. There are no continuous
states, so no model-exchange interface: it is refused.
"""

from __future__ import annotations

from cosim.core.diagram import BlockDiagram
from fmu.exporting.build import FmuSpec, FmuVariable, VariableTable
from fmu.exporting.errors import ExportError
from fmu.exporting.program import c_assignments, c_names, model_check_c

__all__ = ["refuse_model_exchange", "sampled_period", "sampled_spec"]


def sampled_period(diagram: BlockDiagram, names: list[str]) -> float | None:
    """The period P (s) of a selection of sampled blocks (constant blocks may come along); None
    where none is sampled. ExportError where sampled and other blocks mix, or periods differ."""
    times = {n: diagram.blocks[n].sample_time for n in names}
    sampled = [n for n, st in times.items() if st.kind == "discrete"]
    if not sampled:
        return None
    others = [n for n, st in times.items() if st.kind not in ("discrete", "constant")]
    if others:
        raise ExportError(f"blocks {', '.join(sampled)} run sampled and {', '.join(others)} do not: export the "
                          "sampled blocks as one FMU (co-simulation) and the others as another")
    periods = sorted({times[n].period for n in sampled})
    if len(periods) > 1:
        raise ExportError(f"blocks {', '.join(sampled)} run at different periods "
                          f"({', '.join(f'{p:g} s' for p in periods)}): export one FMU per period")
    return float(periods[0])


def sampled_spec(c, diagram: BlockDiagram, names: list[str], model_name: str) -> FmuSpec:
    """The FmuSpec of a composed selection of sampled blocks (``export._Composed`` with a period)."""
    import sympy as sp  # lazy: sympy (0.4-0.8 s) only where equations are built or code generated
    period = c.period
    table = VariableTable()
    variables, slot, add = table.variables, table.slot, table.add
    starts = table.declare(c.parameters, c.states, c.inputs)
    state_vars = [add(FmuVariable(name, 0, variability="discrete", initial="calculated", unit=unit,
                                  description=f"state at the next sample (from {start.name})"), symbol)
                  for (name, symbol, _, unit), start in zip(c.states, starts)]
    output_vars = [add(FmuVariable(name, 0, causality="output", variability="discrete", initial="calculated",
                                   unit=unit, description=description)) for name, _, unit, description in c.outputs]
    names_c = c_names(slot)
    names_c[c.time] = sp.Symbol("M->v.time")

    inputs = {s: n for n, s, *_ in c.inputs}
    dependencies = {v.name: [n for s, n in inputs.items() if s in c.links.closure(e)]
                    for v, (_, e, _, _) in zip(output_vars, c.outputs)}
    at_start = {s: sp.Symbol(st.name, real=True) for (_, s, _, _), st in zip(c.states, starts)}
    settable = {**inputs, **{sym: name for name, sym, *_ in c.parameters}, **{v: v.name for v in at_start.values()}}
    initial_dependencies = {v.name: [n for s, n in settable.items()
                                     if s in {at_start.get(f, f) for f in c.links.closure(e)}]
                            for v, (_, e, _, _) in zip(output_vars, c.outputs)}
    initial_dependencies.update({v.name: [st.name] for v, st in zip(state_vars, starts)})

    outputs = [f"M->v.r[{v.vr}]" for v in output_vars]
    exprs = [e for _, e, _, _ in c.outputs]
    defaults = "\n".join(f"    M->v.r[{v.vr}] = {float(v.start)!r};" for v in variables if v.start is not None)
    init = "\n".join(f"    M->v.r[{s.vr}] = M->v.r[{st.vr}];" for s, st in zip(state_vars, starts))
    # forward Euler as Block.update rounds it: x + P * rate, the rate computed first
    steps = "\n".join(f"    M->v.r[{v.vr}] = " + (f"M->v.r[{v.vr}] + {period!r} * xn[{k}];" if euler else f"xn[{k}];")
                      for k, (v, (_, euler)) in enumerate(zip(state_vars, c.updates)))
    code = f"""
static void model_defaults(ModelInstance *M) {{
{defaults}
{init}
}}
static void model_initialize(ModelInstance *M) {{
{init or "    (void)M;"}
}}
/* at a hit, the outputs from the inputs now; between hits they hold what the hit's doStep left */
static void model_outputs(ModelInstance *M) {{
    if (!sample_hit(M->v.time)) return;
{c_assignments(outputs, exprs, names_c, definitions=c.links.definitions)}
}}
static void model_derivatives(ModelInstance *M) {{ (void)M; }}
static void model_event_indicators(ModelInstance *M, double *z) {{ (void)M; (void)z; }}
static void model_mode_updates(ModelInstance *M, double *mn) {{ (void)M; (void)mn; }}
static int model_unit_apply(ModelInstance *M, int unit, const double *mn) {{ (void)M; (void)unit; (void)mn; return 0; }}
{model_check_c(c.guards, names_c, c.links)}
/* one hit at M->v.time: the outputs and the next state from the state and the inputs now (the
   guards checked on them), then the state stepped */
static fmi2Status model_sample(ModelInstance *M) {{
    double xn[{max(1, len(state_vars))}];
    fmi2Status status;
{c_assignments(outputs + [f"xn[{k}]" for k in range(len(state_vars))], exprs + [e for e, _ in c.updates], names_c,
               definitions=c.links.definitions)}
    (void)xn;
    status = model_check(M);
    if (status != fmi2OK) return status;
{steps}
    return fmi2OK;
}}
"""
    description = (f"blocks {', '.join(names)} of diagram '{diagram.name}' "
                   f"({', '.join(type(diagram.blocks[n]).__name__ for n in names)}), sampled every {period:g} s")
    return FmuSpec(model_name=model_name, variables=variables, c_code=code, states=[], dependencies=dependencies,
                   initial_dependencies=initial_dependencies, description=description,
                   generation_tool="robot-cosim fmu.exporting.sampled", units=[], sample_period=period,
                   event_tolerance=diagram.simulation.event_tolerance)


def refuse_model_exchange(names: list[str], period: float, interfaces: tuple[str, ...]) -> None:
    """ExportError where a sampled selection is asked for model exchange."""
    if "me" in interfaces:
        raise ExportError(f"blocks {', '.join(names)} run sampled (every {period:g} s): they export as "
                          "co-simulation only (--interface cs); model exchange has no sampled blocks")
