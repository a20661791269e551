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
from dataclasses import dataclass, field
from pathlib import Path

import sympy as sp

from blocks.symbolic import equations_of, parameter_value
from cosim.core.diagram import BlockDiagram
from cosim.engines.events import LEAVE, MAX_ITERATIONS
from cosim.errors import CosimError
from fmu.exporting.build import FmuSpec, FmuVariable, build_fmu
from fmu.exporting.program import Links, c_assignments

EVENT_TOLERANCE = 1e-10  # s, as the runtime's (runtime_common.c) and the master's default

__all__ = ["ExportError", "export_fmu", "fmu_ports", "plant_spec"]


class ExportError(CosimError):
    """A selection that has no exportable form; names the block and why."""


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


@dataclass
class _BlockEvents:
    """One block's located events, composed: its modes (FMU name, symbol, start), their updates,
    its indicators, and the resets of its states (state symbol, new value) where it has them."""

    block: str
    modes: list[tuple[str, sp.Symbol, float]]
    updates: list[sp.Expr]
    indicators: list[sp.Expr]
    resets: list[tuple[sp.Symbol, sp.Expr]]


def _element_names(name: str, size: int) -> list[str]:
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
    selected = [n for n in diagram.order if n in names]
    for name in names:
        if name not in diagram.blocks:
            raise ExportError(f"the diagram has no block '{name}'")
        block = diagram.blocks[name]
        if block.sample_time.kind not in ("continuous", "constant"):  # a constant is continuous too
            raise ExportError(f"block '{name}' runs {block.sample_time}; only continuous blocks export")
        if equations_of(block) is None:
            raise ExportError(f"block '{name}' ({type(block).__name__}) has no exportable form: its equations are "
                              "Python code, not symbolic (no equations())")
    time = sp.Symbol("time", real=True)
    feeds = {(c.target.block, c.target.port): c for c in diagram.connections
             if c.target.block in names and c.source.block in names}
    if any(c.source.index is not None or c.target.index is not None for c in feeds.values()):
        raise ExportError("connections of single elements inside the selection do not export yet")
    ports = fmu_ports(diagram, names)

    def fmu_name(block: str, port: str) -> str:
        return ports[(block, port)]

    composed = _Composed([], [], [], [], [], time, [])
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
            for element in _element_names(f"{name}.{st.name}", st.size):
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
                    links[placeholder] = (source.source.block, source.source.port, i)
                continue
            default = port.default if port.default is not None else 0.0
            defaults = list(default) if isinstance(default, (list, tuple)) else [default] * port.size
            for element, symbol, value in zip(_element_names(fmu_name(name, port.name), port.size), symbols, defaults):
                fresh = sp.Symbol(f"in.{element}", real=True)
                subs[symbol] = fresh
                composed.inputs.append((element, fresh, port.unit, port.description, float(value)))
        for port in block.output_ports():
            exprs = [sp.sympify(e).xreplace(subs) for e in eq.outputs[port.name]]
            values[(name, port.name)] = exprs
            for element, expr in zip(_element_names(fmu_name(name, port.name), port.size), exprs):
                composed.outputs.append((element, expr, port.unit, port.description))
        if eq.modes:
            # (xreplace substitutes simultaneously: the old modes in updates, the new ones in resets)
            composed.events.append(_BlockEvents(
                name, modes, [sp.sympify(m.update).xreplace(subs) for m in eq.modes],
                [sp.sympify(z).xreplace(subs) for z in eq.indicators],
                [(subs[x], sp.sympify(r).xreplace(subs)) for x, r in zip(eq.states, eq.resets or [])]))
        composed.derivatives += [sp.sympify(d).xreplace(subs) for d in eq.derivatives]
        composed.guards += [(sp.sympify(g).xreplace(subs), f"block '{name}': {m}") for g, m in eq.guards]
    try:  # kept as named values (see fmu.exporting.program: substituting them is slow)
        composed.links = Links({p: values[(b, port)][i] for p, (b, port, i) in links.items()}, "the selection")
    except CosimError as error:
        raise ExportError(str(error)) from None
    return composed


def _c_name(symbol_to_slot: dict[sp.Symbol, int]) -> dict[sp.Symbol, sp.Symbol]:
    return {s: sp.Symbol(f"M->v.r[{slot}]") for s, slot in symbol_to_slot.items()}


def _c_string(text: str) -> str:
    """A C string literal of ``text`` (printable ASCII kept, everything else escaped)."""
    return '"' + "".join(ch if 32 <= ord(ch) < 127 and ch not in '"\\?' else f"\\{ord(ch) & 0xFF:03o}"
                         for ch in text.encode("ascii", "replace").decode()) + '"'


def _guard_checks(guards: list[tuple[sp.Expr, str]], names: dict[sp.Symbol, sp.Expr], links: Links) -> str:
    """C for model_check: each guard (Equations.guards, e.g. the controller's singularity check)
    evaluated from the current values; the first that is not >= 0 is logged with its block, its
    message and its value, and fails the call (fmi2Error), as the engines stop there."""
    if not guards:
        return "    (void)M;"
    body = c_assignments([f"g[{k}]" for k in range(len(guards))], [g for g, _ in guards], names,
                         definitions=links.definitions)
    log = 'log_message(M, fmi2Error, "logStatusError", "%s: %s = %g < 0 at t = %g"'
    checks = "\n".join(
        f"    if (!(g[{k}] >= 0.0)) {{\n        {log}, {_c_string(message)}, {_c_string(str(expr))}, g[{k}], "
        f"M->v.time);\n        return fmi2Error;\n    }}"
        for k, (expr, message) in enumerate(guards))
    return f"    double g[{len(guards)}];\n{body}\n{checks}"


def _event_code(c: _Composed, names: dict[sp.Symbol, sp.Expr], indicator_vars: list[FmuVariable]) -> str:
    """model_event_indicators and model_event of the selection: at an event each block's modes
    are updated from the values before the pass (all blocks alike), a block whose modes return to
    ones it had at this event keeps its last (as the master's event iteration), the states of a
    block whose modes changed are reset, and again until no mode changes. An indicator left at
    exactly zero schedules a time event LEAVE tolerances later, where the modes follow the sign
    it takes (the master looks there too)."""
    if not c.events:
        return ("static void model_event_indicators(ModelInstance *M, double *z) { (void)M; (void)z; }\n"
                "static void model_event(ModelInstance *M) { (void)M; }")
    indicators = [z for events in c.events for z in events.indicators]
    text = ("static void model_event_indicators(ModelInstance *M, double *z) {\n"
            + c_assignments([f"z[{k}]" for k in range(len(indicators))], indicators, names,
                            definitions=c.links.definitions) + "\n}\n")
    width = max(len(events.modes) for events in c.events)
    # all blocks' new modes from the values before the pass, then applied block by block
    updates = [e for events in c.events for e in events.updates]
    text += ("static void mode_updates(ModelInstance *M, double *mn) {\n"
             + c_assignments([f"mn[{k}]" for k in range(len(updates))], updates, names,
                             definitions=c.links.definitions) + "\n}\n")
    apply, first = [], 0
    for b, events in enumerate(c.events):
        slots = [str(names[symbol]) for _, symbol, _ in events.modes]
        n = len(slots)
        resets = c_assignments([f"xn[{k}]" for k in range(len(events.resets))], [e for _, e in events.resets], names,
                               "    (void)xn;", c.links.definitions)
        write = "\n".join(f"    if ({names[x]} != xn[{k}]) {{ {names[x]} = xn[{k}]; "
                          "M->v.valuesOfContinuousStatesChanged = 1; }" for k, (x, _) in enumerate(events.resets))
        same_as = " && ".join(f"mn[{first + k}] == seen[j][{k}]" for k in range(n))
        differs = " || ".join(f"mn[{first + k}] != {slot}" for k, slot in enumerate(slots))
        assign = " ".join(f"{slot} = mn[{first + k}]; seen[*n_seen][{k}] = mn[{first + k}];"
                          for k, slot in enumerate(slots))
        text += f"""/* block {events.block}: its new modes (from mn) applied, its states reset; whether they changed */
static int block_event_{b}(ModelInstance *M, const double *mn, double seen[][{width}], int *n_seen) {{
    double xn[{max(1, len(events.resets))}];
    int j;
    if (!({differs})) return 0;
    for (j = 0; j < *n_seen; j++) if ({same_as}) return 0;  /* back to modes it had at this event: it keeps its last */
    {assign}
    (*n_seen)++;
{resets}
{write}
    return 1;
}}
"""
        apply.append((b, slots, first))
        first += n
    declare = "\n".join(f"    double seen_{b}[{MAX_ITERATIONS + 1}][{width}];\n    int n_seen_{b} = 1;"
                        for b, *_ in apply)
    start = "\n".join(f"    {'; '.join(f'seen_{b}[0][{k}] = {slot}' for k, slot in enumerate(slots))};"
                      for b, slots, _ in apply)
    one_pass = "\n".join(f"        changed += block_event_{b}(M, mn, seen_{b}, &n_seen_{b});" for b, *_ in apply)
    zeros = " || ".join(f"M->v.r[{v.vr}] == 0.0" for v in indicator_vars)
    text += f"""static void model_event(ModelInstance *M) {{
{declare}
    double mn[{len(updates)}];
    int it, changed;
    M->v.valuesOfContinuousStatesChanged = 0;
{start}
    for (it = 0; it < {MAX_ITERATIONS}; it++) {{
        changed = 0;
        mode_updates(M, mn);
{one_pass}
        model_outputs(M);
        if (!changed) break;
    }}
    if (it == {MAX_ITERATIONS})
        log_message(M, fmi2Warning, "logEvents", "the modes do not settle at t = %g", M->v.time);
    if (M->v.leavePending && M->v.time >= M->v.nextEventTime) {{  /* this was the look */
        M->v.leavePending = 0;
        M->v.nextEventTimeDefined = 0;
    }} else if (!M->v.leavePending && ({zeros})) {{  /* where the zero goes: a look a little later */
        M->v.leavePending = 1;
        M->v.nextEventTimeDefined = 1;
        M->v.nextEventTime = M->v.time + {LEAVE} * {EVENT_TOLERANCE!r};
    }}
}}
"""
    return text


def plant_spec(diagram: BlockDiagram, names: list[str], model_name: str | None = None,
               solver_step: float | None = None) -> FmuSpec:
    """The FmuSpec of the selected blocks (see the module docstring)."""
    c = _compose(diagram, names)
    variables: list[FmuVariable] = []
    slot: dict[sp.Symbol, int] = {}

    def add(var: FmuVariable, symbol: sp.Symbol | None = None) -> FmuVariable:
        var.vr = len(variables)
        variables.append(var)
        if symbol is not None:
            slot[symbol] = var.vr
        return var

    for name, symbol, value, unit, description in c.parameters:
        add(FmuVariable(name, 0, causality="parameter", variability="tunable", initial="exact", start=value,
                        unit=unit, description=description), symbol)
    starts = []
    for name, _symbol, value, unit in c.states:
        base, _, index = name.partition("[")
        start_name = f"{base}_start" + (f"[{index}" if index else "")
        start = add(FmuVariable(start_name, 0, causality="parameter", variability="fixed", initial="exact",
                                start=value, unit=unit, description=f"initial value of {name}"))
        starts.append(start)
    for name, symbol, unit, description, value in c.inputs:
        add(FmuVariable(name, 0, causality="input", start=value, unit=unit, description=description), symbol)
    state_vars = []
    for (name, symbol, _, unit), start in zip(c.states, starts):
        state_vars.append(add(FmuVariable(name, 0, initial="calculated", unit=unit,
                                          description=f"state (from {start.name})"), symbol))
    derivative_vars = [add(FmuVariable(f"der({v.name})", 0, initial="calculated", derivative_of=v.name))
                       for v in state_vars]
    output_vars = [add(FmuVariable(name, 0, causality="output", initial="calculated", unit=unit,
                                   description=description)) for name, _, unit, description in c.outputs]
    mode_vars, indicator_vars = [], []
    for events in c.events:
        for name, symbol, value in events.modes:
            mode_vars.append(add(FmuVariable(name, 0, variability="discrete", initial="exact", start=value,
                                             description=f"mode of block '{events.block}' (changes at events)"),
                                 symbol))
        for k in range(len(events.indicators)):
            indicator_vars.append(add(FmuVariable(f"{events.block}.indicator[{k + 1}]", 0, initial="calculated",
                                                  description=f"event indicator of block '{events.block}'")))
    step = add(FmuVariable("solver_step", 0, causality="parameter", variability="tunable", initial="exact",
                           start=float(solver_step or diagram.simulation.step), unit="s",
                           description="co-simulation: fixed RK4 sub-step of doStep (at most this long)"))
    time_slot = sp.Symbol("M->v.time")
    names_c = _c_name(slot)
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
    guard_code = _guard_checks(c.guards, names_c, c.links)
    settle = "\n    model_outputs(M);\n    model_event(M);  /* the modes settled at the start */" if c.events else ""
    defaults = "\n".join(f"    M->v.r[{v.vr}] = {float(v.start)!r};" for v in variables if v.start is not None)
    init = "\n".join(f"    M->v.r[{s.vr}] = M->v.r[{st.vr}];" for s, st in zip(state_vars, starts))
    code = f"""
static void model_defaults(ModelInstance *M) {{
{defaults}
{init}
}}
static void model_initialize(ModelInstance *M) {{
{init or "    (void)M;"}{settle}
}}
static void model_outputs(ModelInstance *M) {{
{c_assignments([f"M->v.r[{v.vr}]" for v in output_vars] + [f"M->v.r[{v.vr}]" for v in indicator_vars],
               [e for _, e, _, _ in c.outputs] + [z for events in c.events for z in events.indicators], names_c,
               definitions=c.links.definitions)}
}}
static void model_derivatives(ModelInstance *M) {{
{c_assignments([f"M->v.r[{v.vr}]" for v in derivative_vars], c.derivatives, names_c,
               definitions=c.links.definitions)}
}}
{_event_code(c, names_c, indicator_vars)}
static fmi2Status model_check(ModelInstance *M) {{
    int k;
{guard_code}
    for (k = 0; k < N_REALS; k++) {{
        if (!isfinite(M->v.r[k])) {{
            log_message(M, fmi2Error, "logStatusError", "variable %d is not finite at t = %g", k, M->v.time);
            return fmi2Error;
        }}
    }}
    return fmi2OK;
}}
"""
    # the exact Jacobian of (derivatives, outputs) by (states, inputs), for GetDirectionalDerivative
    knowns = [s for _, s, _, _ in c.states] + [s for _, s, *_ in c.inputs]
    unknowns = list(c.derivatives) + [e for _, e, _, _ in c.outputs]
    jacobian, definitions = c.links.jacobian(unknowns, knowns)
    body = c_assignments([f"J[{k}]" for k in range(len(jacobian))], jacobian, names_c, "    (void)M; (void)J;",
                         definitions, share=False)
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
                   generation_tool="robot-cosim fmu.exporting.export")


def export_fmu(diagram: BlockDiagram, names: list[str], out: str | Path, fmi_version: int = 2,
               interfaces: tuple[str, ...] = ("cs", "me"), solver_step: float | None = None) -> Path:
    """Write ``out`` (.fmu): the selected blocks as one FMU, compiled for this platform, with
    its C sources inside. Raises ExportError naming the block that cannot be exported."""
    if not names:
        raise ExportError("no blocks selected (--blocks a,b)")
    for interface in interfaces:
        if interface not in ("cs", "me"):
            raise ExportError(f"unknown interface '{interface}' (cs, me)")
    identifier = re.sub(r"\W", "_", Path(out).stem)
    spec = plant_spec(diagram, names, model_name=identifier, solver_step=solver_step)
    return build_fmu(spec, out, identifier=identifier, interfaces=tuple(interfaces), fmi_version=fmi_version)
