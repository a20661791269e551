"""Export continuous symbolic blocks of a diagram, and the connections among them, as one FMU.

The FMU's equations are the blocks' own ``equations()`` (sympy), composed along the diagram's
connections and printed as C; the numeric code the master runs is derived from the same
expressions, so the two cannot drift apart. Inputs are the selected blocks' inputs not fed from
inside the selection; outputs are all their outputs; numeric parameters become tunable FMU
parameters ``block.param`` (initial values: fixed ones); states start from the blocks' start values.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

import sympy as sp

from blocks.symbolic import equations_of, parameter_value, symbolic_jacobian
from cosim.core.diagram import BlockDiagram
from cosim.errors import CosimError
from fmu.exporting.build import FmuSpec, FmuVariable, build_fmu

__all__ = ["ExportError", "c_assignments", "export_fmu", "plant_spec"]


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


def _element_names(name: str, size: int) -> list[str]:
    return [name] if size == 1 else [f"{name}[{i + 1}]" for i in range(size)]


def _compose(diagram: BlockDiagram, names: list[str]) -> _Composed:
    selected = [n for n in diagram.order if n in names]
    for name in names:
        if name not in diagram.blocks:
            raise ExportError(f"the diagram has no block '{name}'")
        block = diagram.blocks[name]
        if block.sample_time.kind != "continuous":
            raise ExportError(f"block '{name}' runs {block.sample_time}; only continuous blocks export")
        if equations_of(block) is None:
            raise ExportError(f"block '{name}' ({type(block).__name__}) has no exportable form: its equations are "
                              "Python code, not symbolic (no equations())")
    time = sp.Symbol("time", real=True)
    feeds = {(c.target.block, c.target.port): c for c in diagram.connections
             if c.target.block in names and c.source.block in names}
    if any(c.source.index is not None or c.target.index is not None for c in feeds.values()):
        raise ExportError("connections of single elements inside the selection do not export yet")
    port_names = [p.name for n in selected for p in diagram.blocks[n].output_ports()]
    in_names = [p.name for n in selected for p in diagram.blocks[n].input_ports()
                if (n, p.name) not in feeds]
    clash = {x for x in port_names + in_names if (port_names + in_names).count(x) > 1}

    def fmu_name(block: str, port: str) -> str:
        return f"{block}_{port}" if port in clash else port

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
        composed.derivatives += [sp.sympify(d).xreplace(subs) for d in eq.derivatives]
        composed.guards += [(sp.sympify(g).xreplace(subs), f"block '{name}': {m}") for g, m in eq.guards]
    resolved = {p: values[(b, port)][i] for p, (b, port, i) in links.items()}

    def resolve(expr: sp.Expr) -> sp.Expr:
        for _ in range(len(selected) + 1):  # no algebraic loops: depth <= number of blocks
            if not expr.free_symbols & resolved.keys():
                return expr
            expr = expr.xreplace(resolved)
        raise ExportError("the selection contains an algebraic loop")

    composed.outputs = [(n, resolve(e), u, d) for n, e, u, d in composed.outputs]
    composed.derivatives = [resolve(e) for e in composed.derivatives]
    composed.guards = [(resolve(g), m) for g, m in composed.guards]
    return composed


def _c_name(symbol_to_slot: dict[sp.Symbol, int]) -> dict[sp.Symbol, sp.Symbol]:
    return {s: sp.Symbol(f"M->v.r[{slot}]") for s, slot in symbol_to_slot.items()}


def c_assignments(targets: list[str], exprs: list[sp.Expr], names: dict[sp.Symbol, sp.Expr],
                  empty: str = "    (void)M;") -> str:
    """C statements ``target = expr;`` with the symbols renamed by ``names`` (to C lvalues) and
    common subexpressions shared as local constants; ``empty`` stands in for no statement."""
    common, reduced = sp.cse([sp.sympify(e).xreplace(names) for e in exprs], symbols=sp.numbered_symbols("tmp"))
    lines = [f"    const double {s} = {sp.ccode(e)};" for s, e in common]
    lines += [f"    {target} = {sp.ccode(e)};" for target, e in zip(targets, reduced)]
    return "\n".join(lines) if lines else empty


def _c_string(text: str) -> str:
    """A C string literal of ``text`` (printable ASCII kept, everything else escaped)."""
    return '"' + "".join(ch if 32 <= ord(ch) < 127 and ch not in '"\\?' else f"\\{ord(ch) & 0xFF:03o}"
                         for ch in text.encode("ascii", "replace").decode()) + '"'


def _guard_checks(guards: list[tuple[sp.Expr, str]], names: dict[sp.Symbol, sp.Expr]) -> str:
    """C for model_check: each guard (Equations.guards, e.g. the controller's singularity check)
    evaluated from the current values; the first that is not >= 0 is logged with its block, its
    message and its value, and fails the call (fmi2Error), as the engines stop there."""
    if not guards:
        return "    (void)M;"
    body = c_assignments([f"g[{k}]" for k in range(len(guards))], [g for g, _ in guards], names)
    log = 'log_message(M, fmi2Error, "logStatusError", "%s: %s = %g < 0 at t = %g"'
    checks = "\n".join(
        f"    if (!(g[{k}] >= 0.0)) {{\n        {log}, {_c_string(message)}, {_c_string(str(expr))}, g[{k}], "
        f"M->v.time);\n        return fmi2Error;\n    }}"
        for k, (expr, message) in enumerate(guards))
    return f"    double g[{len(guards)}];\n{body}\n{checks}"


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
        free = expr.free_symbols
        return [n for s, n in known.items() if s in free]

    dependencies = {v.name: deps(e) for v, (_, e, _, _) in zip(output_vars, c.outputs)}
    dependencies.update({v.name: deps(e) for v, e in zip(derivative_vars, c.derivatives)})
    # at initialisation the states are their start parameters; unknowns depend on inputs and parameters
    at_start = {s: sp.Symbol(st.name, real=True) for (_, s, _, _), st in zip(c.states, starts)}
    settable = {**{s: n for n, s in input_symbols.items()},
                **{sym: name for name, sym, *_ in c.parameters}, **{v: v.name for v in at_start.values()}}

    def initial_deps(expr: sp.Expr) -> list[str]:
        free = expr.xreplace(at_start).free_symbols
        return [n for s, n in settable.items() if s in free]

    initial_dependencies = {v.name: initial_deps(e) for v, (_, e, _, _) in zip(output_vars, c.outputs)}
    initial_dependencies.update({v.name: initial_deps(e) for v, e in zip(derivative_vars, c.derivatives)})
    initial_dependencies.update({v.name: [st.name] for v, st in zip(state_vars, starts)})
    guard_code = _guard_checks(c.guards, names_c)
    defaults = "\n".join(f"    M->v.r[{v.vr}] = {float(v.start)!r};" for v in variables if v.start is not None)
    init = "\n".join(f"    M->v.r[{s.vr}] = M->v.r[{st.vr}];" for s, st in zip(state_vars, starts))
    code = f"""
static void model_defaults(ModelInstance *M) {{
{defaults}
{init}
}}
static void model_initialize(ModelInstance *M) {{
{init or "    (void)M;"}
}}
static void model_outputs(ModelInstance *M) {{
{c_assignments([f"M->v.r[{v.vr}]" for v in output_vars], [e for _, e, _, _ in c.outputs], names_c)}
}}
static void model_derivatives(ModelInstance *M) {{
{c_assignments([f"M->v.r[{v.vr}]" for v in derivative_vars], c.derivatives, names_c)}
}}
static void model_event_indicators(ModelInstance *M, double *z) {{ (void)M; (void)z; }}
static void model_event(ModelInstance *M) {{ (void)M; }}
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
    jacobian = list(symbolic_jacobian(sp.Matrix(unknowns), knowns))
    body = c_assignments([f"J[{k}]" for k in range(len(jacobian))], jacobian, names_c, "    (void)M; (void)J;")
    code += "static void model_jacobian(ModelInstance *M, double *J) {\n" + body + "\n}\n"
    jacobian_names = ([v.name for v in derivative_vars] + [v.name for v in output_vars],
                      [v.name for v in state_vars] + [name for name, *_ in c.inputs])
    model_name = model_name or f"{diagram.name}_{'_'.join(names)}"
    description = (f"blocks {', '.join(names)} of diagram '{diagram.name}' "
                   f"({', '.join(type(diagram.blocks[n]).__name__ for n in names)})")
    return FmuSpec(model_name=model_name, variables=variables, c_code=code, states=[v.name for v in state_vars],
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
