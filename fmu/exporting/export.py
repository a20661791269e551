"""Export continuous symbolic blocks of a diagram, and the connections among them, as one FMU.

The FMU's equations are the blocks' own ``equations()`` (sympy), composed along the diagram's
connections and printed as C; the numeric code the master runs is derived from the same
expressions, so the two cannot drift apart. Inputs are the selected blocks' inputs not fed from
inside the selection; outputs are all their outputs; numeric parameters become tunable FMU
parameters ``block.param`` (initial values: fixed ones); states start from the blocks' start values.
"""

from __future__ import annotations

import collections
import re
from collections.abc import Callable, Collection
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

from blocks.symbolic import equations_of, parameter_value
from cosim.core.diagram import BlockDiagram
from cosim.core.solvers import SOLVER_TABLEAUS
from cosim.errors import CosimError
from fmu.exporting.build import FmuSpec, FmuVariable, VariableTable, build_fmu
from fmu.exporting.errors import ExportError
from fmu.exporting.latched import latch
from fmu.exporting.loops import Tear, loop_defines, torn_inputs
from fmu.exporting.program import Links, c_assignments, c_names, model_check_c
from fmu.exporting.sampled import refuse_model_exchange, sampled_period, sampled_spec
from fmu.exporting.time_events import TimeModes, is_timed_source, time_event_code

if TYPE_CHECKING:  # annotations only
    import sympy as sp

__all__ = ["ExportError", "element_names", "export_fmu", "fmu_ports", "plant_spec"]


@dataclass
class _Composed:
    states: list[tuple[str, sp.Symbol, float, str | None]]  # (name, symbol, start, unit)
    derivatives: list[sp.Expr]
    inputs: list[tuple[str, sp.Symbol, str | None, str, float]]  # (fmu name, symbol, unit, description, start)
    outputs: list[tuple[str, sp.Expr, str | None, str]]
    parameters: list[tuple[str, sp.Symbol, float, str | None, str]]
    time: sp.Symbol
    guards: list[tuple[sp.Expr, str]]  # (expression >= 0 required, "block: message")
    events: list[_BlockEvents] = field(default_factory=list)
    #: the connections inside the selection: each input's placeholder = its source's output
    links: Links | None = None
    #: the torn inputs of its algebraic loops (fmu.exporting.loops), what each must equal, the cycles
    tears: list[Tear] = field(default_factory=list)
    tear_values: list[sp.Expr] = field(default_factory=list)
    cycles: list[str] = field(default_factory=list)
    #: the times (expressions of the parameters) at which sources switch: the FMU's time events
    time_events: list[sp.Expr] = field(default_factory=list)
    #: s: the period of a selection of sampled blocks (fmu.exporting.sampled); None: continuous
    period: float | None = None
    #: a sampled selection's state at the next hit, per state: (expression, whether it is a rate
    #: stepped by forward Euler over the period, x + P * rate, as ``Block.update``, or the next value)
    updates: list[tuple[sp.Expr, bool]] = field(default_factory=list)


@dataclass
class _BlockEvents:
    """One block's located events, composed: its modes (FMU name, symbol, start), their updates,
    its indicators, and the resets of its states (state symbol, new value) where it has them."""

    block: str
    modes: list[tuple[str, sp.Symbol, float]]
    updates: list[sp.Expr]
    indicators: list[sp.Expr]
    resets: list[tuple[sp.Symbol, sp.Expr]]


def _input_size(diagram: BlockDiagram, block: str, port: str) -> int:
    return next(p.size for p in diagram.blocks[block].input_ports() if p.name == port)


def element_names(name: str, size: int) -> list[str]:
    """The FMU variables of a port ``name`` of ``size`` elements: ``name``, or ``name[1]`` ... ``name[size]``."""
    return [name] if size == 1 else [f"{name}[{i + 1}]" for i in range(size)]


def fmu_ports(diagram: BlockDiagram, names: list[str]) -> dict[tuple[str, str], str]:
    """The FMU port name of each (block, port) the selection's FMU has: every output, and every
    input not fed from inside the selection; ``block_port`` where two blocks' names clash.
    Vector ports are the FMU variables ``name[1]`` ... ``name[n]``."""
    selected = [n for n in diagram.order if n in names]
    fed = {(c.target.block, c.target.port) for c in diagram.connections
           if c.target.block in names and c.source.block in names}
    outer = [(n, p.name) for n in selected for p in diagram.blocks[n].output_ports()]
    outer += [(n, p.name) for n in selected for p in diagram.blocks[n].input_ports() if (n, p.name) not in fed]
    count = collections.Counter(port for _, port in outer)
    return {(n, port): f"{n}_{port}" if count[port] > 1 else port for n, port in outer}


def _compose(diagram: BlockDiagram, names: list[str]) -> _Composed:
    import sympy as sp  # lazy: sympy (0.4-0.8 s) only where equations are built or code generated
    selected = [n for n in diagram.order if n in names]
    for name in names:
        if name not in diagram.blocks:
            raise ExportError(f"the diagram has no block '{name}'")
        block = diagram.blocks[name]
        if equations_of(block) is None:
            raise ExportError(f"block '{name}' ({type(block).__name__}) has no exportable form: its equations are "
                              "Python code, not symbolic (no equations())")
    period = sampled_period(diagram, names)
    if period is None:
        for name in names:
            block = diagram.blocks[name]
            if block.sample_time.kind not in ("continuous", "constant") and not is_timed_source(block):
                raise ExportError(f"block '{name}' runs {block.sample_time}; only continuous blocks, sources "
                                  "that switch at given times (Step) and sampled blocks export")
    time = sp.Symbol("time", real=True)
    feeds = {(c.target.block, c.target.port): c for c in diagram.connections
             if c.target.block in names and c.source.block in names}
    for c in feeds.values():  # one element of a vector output into a whole scalar input: a link of that element
        if c.target.index is not None or (c.source.index is not None and
                                          _input_size(diagram, c.target.block, c.target.port) != 1):
            raise ExportError(f"connection {c.source} -> {c.target}: connections into single elements of an input "
                              "inside the selection do not export yet (connect whole ports, or a source element to "
                              "a scalar input)")
    ports = fmu_ports(diagram, names)
    try:
        torn, cycles = torn_inputs(diagram, names, feeds)
    except CosimError as error:
        raise ExportError(str(error)) from None

    def fmu_name(block: str, port: str) -> str:
        return ports[(block, port)]

    if period is not None and torn:
        raise ExportError(f"the sampled blocks {', '.join(names)} form an algebraic loop ({'; '.join(cycles)}): "
                          "a loop among sampled blocks does not export yet (break it with a UnitDelay)")
    composed = _Composed([], [], [], [], [], time, [], cycles=cycles, period=period)
    values: dict[tuple[str, str], list[sp.Expr]] = {}
    links: dict[sp.Symbol, tuple[str, str, int]] = {}  # placeholder -> (source block, port, element)
    for name in selected:
        block = diagram.blocks[name]
        eq = equations_of(block)
        subs: dict[sp.Symbol, sp.Expr] = {eq.time: time}
        for pname, symbol in eq.parameters.items():
            fresh = sp.Symbol(f"{name}.{pname}", real=True)
            subs[symbol] = fresh
            decl = next((p for p in block.parameters if p.name == pname.split("[")[0]), None)
            composed.parameters.append((f"{name}.{pname}", fresh, parameter_value(block, pname),
                                        decl.unit if decl else None,
                                        decl.description if decl else f"derived by {type(block).__name__}"))
        start = block.initial_state()
        k = 0
        for st in block.states():
            for element in element_names(f"{name}.{st.name}", st.size):
                fresh = sp.Symbol(element, real=True)
                subs[eq.states[k]] = fresh
                composed.states.append((element, fresh, float(start[k]), st.unit))
                k += 1
        modes = []  # located events: the modes become discrete variables
        for mode, mode_start in zip(eq.modes, block.mode_starts()):
            fresh = sp.Symbol(f"{name}.{mode.symbol}", real=True)
            subs[mode.symbol] = fresh
            modes.append((f"{name}.{mode.symbol}", fresh, float(mode_start)))
        for port in block.input_ports():
            symbols = eq.inputs[port.name]
            source = feeds.get((name, port.name))
            if source is not None:  # resolved below, once every output is known
                for i, symbol in enumerate(symbols):
                    placeholder = sp.Symbol(f"link.{name}.{port.name}[{i}]", real=True)
                    subs[symbol] = placeholder
                    element = (source.source.block, source.source.port, i + (source.source.index or 0))
                    if (name, port.name) in torn:  # an unknown of a loop, solved in model_outputs
                        composed.tears.append(Tear(placeholder, element,
                                                   element_names(f"loop.{name}.{port.name}", port.size)[i]))
                    else:
                        links[placeholder] = element
                continue
            default = port.default if port.default is not None else 0.0
            defaults = list(default) if isinstance(default, (list, tuple)) else [default] * port.size
            for element, symbol, value in zip(element_names(fmu_name(name, port.name), port.size), symbols, defaults):
                fresh = sp.Symbol(f"in.{element}", real=True)
                subs[symbol] = fresh
                composed.inputs.append((element, fresh, port.unit, port.description, float(value)))
        timed = TimeModes(name, time) if is_timed_source(block) else None
        for port in block.output_ports():
            exprs = [sp.sympify(e).xreplace(subs) for e in eq.outputs[port.name]]
            if timed is not None:  # its switches at given times: modes set by time events (a Step)
                exprs = [timed.held(e) for e in exprs]
            values[(name, port.name)] = exprs
            for element, expr in zip(element_names(fmu_name(name, port.name), port.size), exprs):
                composed.outputs.append((element, expr, port.unit, port.description))
        if timed is not None and timed.modes:
            at = {symbol: value for _, symbol, value, *_ in composed.parameters}
            composed.events.append(_BlockEvents(name, timed.mode_list(at), timed.updates, [], []))
            composed.time_events += timed.thresholds
        if eq.modes:
            # (xreplace substitutes simultaneously: the old modes in updates, the new ones in resets)
            composed.events.append(_BlockEvents(
                name, modes, [sp.sympify(m.update).xreplace(subs) for m in eq.modes],
                [sp.sympify(z).xreplace(subs) for z in eq.indicators],
                [(subs[x], sp.sympify(r).xreplace(subs)) for x, r in zip(eq.states, eq.resets or [])]))
        if period is None:
            composed.derivatives += [sp.sympify(d).xreplace(subs) for d in eq.derivatives]
        elif block.sample_time.kind == "discrete":  # (a constant block has no states)
            if eq.modes:
                raise ExportError(f"block '{name}' switches (modes located as events) and runs sampled: a sampled "
                                  "block with switches does not export yet")
            euler = eq.updates is None
            composed.updates += [(sp.sympify(e).xreplace(subs), euler)
                                 for e in (eq.derivatives if euler else eq.updates)]
        composed.guards += [(sp.sympify(g).xreplace(subs), f"block '{name}': {m}") for g, m in eq.guards]
    try:  # kept as named values (see fmu.exporting.program: substituting them is slow)
        composed.links = Links({p: values[(b, port)][i] for p, (b, port, i) in links.items()}, "the selection")
    except CosimError as error:
        raise ExportError(str(error)) from None
    composed.tear_values = [values[(b, port)][i] for b, port, i in (t.source for t in composed.tears)]
    composed.links.unknowns([t.unknown for t in composed.tears], composed.tear_values)
    return composed


def _tear_code(c: _Composed, names: dict[sp.Symbol, sp.Expr]) -> str:
    """model_tear_values (what each torn value must equal, from the values now) and
    model_tear_jacobian (their derivatives by the torn values, row-major) for ``solve_tears``."""
    if not c.tears:
        return ""
    unknowns = [t.unknown for t in c.tears]
    entries, definitions = c.links.jacobian(c.tear_values, unknowns)
    return ("static void model_tear_values(ModelInstance *M, double *g) {\n"
            + c_assignments([f"g[{k}]" for k in range(len(unknowns))], c.tear_values, names,
                            definitions=c.links.definitions)
            + "\n}\nstatic void model_tear_jacobian(ModelInstance *M, double *J) {\n"
            + c_assignments([f"J[{k}]" for k in range(len(entries))], entries, names, "    (void)M; (void)J;",
                            definitions, share=False) + "\n}\n")


def _event_code(c: _Composed, names: dict[sp.Symbol, sp.Expr]) -> str:
    """model_event_indicators, model_mode_updates and model_unit_apply of the selection, the hooks
    the C runtime's event iteration calls (``runtime/cosim_runtime.c``, as the engines): the new
    modes from the values now (``runtime_common.c`` computes them for each block as its turn in a
    pass comes, after the blocks before it changed: Gauss-Seidel), then one block's applied and its
    states reset where they changed."""
    if not c.events:
        return ("static void model_event_indicators(ModelInstance *M, double *z) { (void)M; (void)z; }\n"
                "static void model_mode_updates(ModelInstance *M, double *mn) { (void)M; (void)mn; }\n"
                "static int model_unit_apply(ModelInstance *M, int unit, const double *mn) "
                "{ (void)M; (void)unit; (void)mn; return 0; }")
    indicators = [z for events in c.events for z in events.indicators]
    text = ("static void model_event_indicators(ModelInstance *M, double *z) {\n"
            + c_assignments([f"z[{k}]" for k in range(len(indicators))], indicators, names,
                            definitions=c.links.definitions) + "\n}\n")
    updates = [e for events in c.events for e in events.updates]
    text += ("static void model_mode_updates(ModelInstance *M, double *mn) {\n"
             + c_assignments([f"mn[{k}]" for k in range(len(updates))], updates, names,
                             definitions=c.links.definitions) + "\n}\n")
    cases, first = [], 0
    for b, events in enumerate(c.events):
        slots = [str(names[symbol]) for _, symbol, _ in events.modes]
        resets = c_assignments([f"xn[{k}]" for k in range(len(events.resets))], [e for _, e in events.resets], names,
                               "    (void)xn;", c.links.definitions)
        write = "\n".join(f"    {names[x]} = xn[{k}];" for k, (x, _) in enumerate(events.resets))
        differs = " || ".join(f"mn[{first + k}] != {slot}" for k, slot in enumerate(slots))
        assign = " ".join(f"{slot} = mn[{first + k}];" for k, slot in enumerate(slots))
        reset = " || ".join(f"{names[x]} != xn[{k}]" for k, (x, _) in enumerate(events.resets)) or "0"
        text += f"""/* block {events.block}: its new modes applied, its states reset: 1 where its modes changed, 2 where
   only its states did (as the compiled engine's on_event) */
static int unit_apply_{b}(ModelInstance *M, const double *mn) {{
    double xn[{max(1, len(events.resets))}];
    int changed = {differs}, reset;
    if (changed) {{ {assign} }}
{resets}
    reset = {reset};
{write}
    (void)reset;
    return changed ? 1 : reset ? 2 : 0;
}}
"""
        cases.append(f"    case {b}: return unit_apply_{b}(M, mn);")
        first += len(slots)
    text += ("static int model_unit_apply(ModelInstance *M, int unit, const double *mn) {\n    switch (unit) {\n"
             + "\n".join(cases) + "\n    }\n    return 0;\n}\n")
    return text


def plant_spec(diagram: BlockDiagram, names: list[str], model_name: str | None = None,
               solver_step: float | None = None) -> FmuSpec:
    """The FmuSpec of the selected blocks (see the module docstring)."""
    import sympy as sp  # lazy: sympy (0.4-0.8 s) only where equations are built or code generated
    c = _compose(diagram, names)
    if c.period is not None:
        return sampled_spec(c, diagram, names, model_name or f"{diagram.name}_{'_'.join(names)}")
    table = VariableTable()
    variables, slot, add = table.variables, table.slot, table.add
    starts = table.declare(c.parameters, c.states, c.inputs)
    state_vars = []
    for (name, symbol, _, unit), start in zip(c.states, starts):
        state_vars.append(add(FmuVariable(name, 0, initial="calculated", unit=unit,
                                          description=f"state (from {start.name})"), symbol))
    derivative_vars = [add(FmuVariable(f"der({v.name})", 0, initial="calculated", derivative_of=v.name))
                       for v in state_vars]
    output_vars = [add(FmuVariable(name, 0, causality="output", initial="calculated", unit=unit,
                                   description=description)) for name, _, unit, description in c.outputs]
    tear_vars = [add(FmuVariable(t.name, 0, initial="calculated",
                                 description=f"torn value of an algebraic loop: {t.source[0]}.{t.source[1]} "
                                             f"solved by Newton's method"), t.unknown) for t in c.tears]
    mode_vars, indicator_vars, units = [], [], []
    for events in c.events:  # the modes contiguous (the runtime reads them as one array), then the indicators
        units.append({"name": events.block, "first_mode": len(mode_vars), "n_modes": len(events.modes),
                      "first_indicator": sum(len(e.indicators) for e in c.events[:len(units)])})
        for name, symbol, value in events.modes:
            mode_vars.append(add(FmuVariable(name, 0, variability="discrete", initial="exact", start=value,
                                             description=f"mode of block '{events.block}' (changes at events)"),
                                 symbol))
    for events in c.events:
        for k in range(len(events.indicators)):
            indicator_vars.append(add(FmuVariable(f"{events.block}.indicator[{k + 1}]", 0, initial="calculated",
                                                  description=f"event indicator of block '{events.block}'")))
    state_index = {symbol: k for k, (_, symbol, _, _) in enumerate(c.states)}
    for unit, events in zip(units, c.events):  # the states a block resets are its own, contiguous
        own = sorted(state_index[x] for x, _ in events.resets) or [0]
        unit.update(first_state=own[0], n_states=len(events.resets))
    step = add(FmuVariable("solver_step", 0, causality="parameter", variability="tunable", initial="exact",
                           start=float(solver_step or diagram.simulation.step), unit="s",
                           description="co-simulation: the Runge-Kutta sub-step of doStep (at most this long)"))
    time_slot = sp.Symbol("M->v.time")
    names_c = c_names(slot)
    names_c[c.time] = time_slot

    state_symbols = {v.name: s for (_, s, _, _), v in zip(c.states, state_vars)}
    input_symbols = {name: s for name, s, *_ in c.inputs}
    known = {**{s: n for n, s in state_symbols.items()}, **{s: n for n, s in input_symbols.items()}}

    def deps(expr: sp.Expr) -> list[str]:
        free = c.links.closure(expr)
        return [n for s, n in known.items() if s in free]

    dependencies = {v.name: deps(e) for v, (_, e, _, _) in zip(output_vars, c.outputs)}
    dependencies.update({v.name: deps(e) for v, e in zip(derivative_vars, c.derivatives)})
    # at initialisation the states are their start parameters; unknowns depend on inputs and parameters
    at_start = {s: sp.Symbol(st.name, real=True) for (_, s, _, _), st in zip(c.states, starts)}
    settable = {**{s: n for n, s in input_symbols.items()},
                **{sym: name for name, sym, *_ in c.parameters}, **{v: v.name for v in at_start.values()}}

    def initial_deps(expr: sp.Expr) -> list[str]:
        free = {at_start.get(s, s) for s in c.links.closure(expr)}
        return [n for s, n in settable.items() if s in free]

    initial_dependencies = {v.name: initial_deps(e) for v, (_, e, _, _) in zip(output_vars, c.outputs)}
    initial_dependencies.update({v.name: initial_deps(e) for v, e in zip(derivative_vars, c.derivatives)})
    initial_dependencies.update({v.name: [st.name] for v, st in zip(state_vars, starts)})
    defaults = "\n".join(f"    M->v.r[{v.vr}] = {float(v.start)!r};" for v in variables if v.start is not None)
    init = "\n".join(f"    M->v.r[{s.vr}] = M->v.r[{st.vr}];" for s, st in zip(state_vars, starts))
    solve = "    if (solve_tears(M)) return;  /* (model_check reports it) */\n" if c.tears else ""
    code = f"""
static void model_defaults(ModelInstance *M) {{
{defaults}
{init}
}}
static void model_initialize(ModelInstance *M) {{  /* (the runtime settles the modes after it) */
{init or "    (void)M;"}
}}
{_tear_code(c, names_c)}
static void model_outputs(ModelInstance *M) {{
{solve}{c_assignments([f"M->v.r[{v.vr}]" for v in output_vars] + [f"M->v.r[{v.vr}]" for v in indicator_vars],
               [e for _, e, _, _ in c.outputs] + [z for events in c.events for z in events.indicators], names_c,
               definitions=c.links.definitions)}
}}
static void model_derivatives(ModelInstance *M) {{
{c_assignments([f"M->v.r[{v.vr}]" for v in derivative_vars], c.derivatives, names_c,
               definitions=c.links.definitions)}
}}
{_event_code(c, names_c)}
{time_event_code(c.time_events, c.links, names_c)}
{model_check_c(c.guards, names_c, c.links)}
"""
    # the exact Jacobian of (derivatives, outputs) by (states, inputs), for GetDirectionalDerivative
    knowns = [s for _, s, _, _ in c.states] + [s for _, s, *_ in c.inputs]
    unknowns = list(c.derivatives) + [e for _, e, _, _ in c.outputs]
    # with loops: by the torn values too, the implicit part added by the runtime (tear_jacobian)
    jacobian, definitions = c.links.jacobian(unknowns + c.tear_values, knowns + [t.unknown for t in c.tears])
    target = "B" if c.tears else "J"
    body = c_assignments([f"{target}[{k}]" for k in range(len(jacobian))], jacobian, names_c,
                         "    (void)M; (void)J;", definitions, share=False)
    if c.tears:
        body = (f"    double B[{len(jacobian)}];  /* d(unknowns, tear values)/d(knowns, torn values) */\n"
                f"{body}\n    tear_jacobian(B, {len(unknowns)}, {len(knowns)}, J);")
    # thousands of single-operation locals: gcc -O2 spends seconds on this one function, which
    # importers call rarely (linearisation, an implicit solver's Newton matrix); optimised less
    code += "JACOBIAN_FUNCTION static void model_jacobian(ModelInstance *M, double *J) {\n" + body + "\n}\n"
    jacobian_names = ([v.name for v in derivative_vars] + [v.name for v in output_vars],
                      [v.name for v in state_vars] + [name for name, *_ in c.inputs])
    model_name = model_name or f"{diagram.name}_{'_'.join(names)}"
    description = (f"blocks {', '.join(names)} of diagram '{diagram.name}' "
                   f"({', '.join(type(diagram.blocks[n]).__name__ for n in names)})")
    return FmuSpec(model_name=model_name, variables=variables, c_code=code, states=[v.name for v in state_vars],
                   n_event_indicators=len(indicator_vars), event_indicators=[v.name for v in indicator_vars],
                   # exact switches located by the importer's solver need its error well below the plant's scales
                   tolerance=1e-10 if indicator_vars else None,
                   dependencies=dependencies, initial_dependencies=initial_dependencies, cs_substep=step.name,
                   description=description, jacobian=jacobian_names,
                   generation_tool="robot-cosim fmu.exporting.export", units=units,
                   first_mode_vr=mode_vars[0].vr if mode_vars else 0,
                   tableau=SOLVER_TABLEAUS[diagram.simulation.solver],
                   event_tolerance=diagram.simulation.event_tolerance, n_time_events=len(c.time_events),
                   loop_defines=loop_defines(len(c.tears), [v.vr for v in tear_vars], c.cycles,
                                             diagram.simulation.loop_tolerance, diagram.simulation.loop_max_iterations))


def export_fmu(diagram: BlockDiagram, names: list[str], out: str | Path, fmi_version: int = 2,
               interfaces: tuple[str, ...] | None = None, solver_step: float | None = None,
               latched_outputs: Collection[str] | Callable[[FmuSpec], Collection[str]] = ()) -> Path:
    """Write ``out`` (.fmu): the selected blocks as one FMU, compiled for this platform, with
    its C sources inside; ``interfaces`` default: cs and me, cs alone for sampled blocks
    (``fmu.exporting.sampled``) and where outputs are latched: ``latched_outputs``, FMU output
    names or a function of the FMU's spec giving them (``fmu.exporting.latched``). Raises
    ExportError naming the block that cannot be exported."""
    if not names:
        raise ExportError("no blocks selected (--blocks a,b)")
    for interface in interfaces or ():
        if interface not in ("cs", "me"):
            raise ExportError(f"unknown interface '{interface}' (cs, me)")
    identifier = re.sub(r"\W", "_", Path(out).stem)
    spec = plant_spec(diagram, names, model_name=identifier, solver_step=solver_step)
    if spec.sample_period is not None:
        interfaces = interfaces or ("cs",)
        refuse_model_exchange(names, spec.sample_period, interfaces)
    latched = latched_outputs(spec) if callable(latched_outputs) else latched_outputs
    if latched:
        interfaces = interfaces or ("cs",)
        latch(spec, latched, interfaces)
    interfaces = interfaces or ("cs", "me")
    return build_fmu(spec, out, identifier=identifier, interfaces=tuple(interfaces), fmi_version=fmi_version)
