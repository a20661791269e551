"""Building FMUs from a model description and C code for ``fmu/c/fmi2_runtime.c``: the XML,
the compile with the machine's C compiler, the archive. Used by the exporter and by the tests,
which build every FMU they load."""

from __future__ import annotations

import shutil
import subprocess
import tempfile
import uuid
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from cosim.core.solvers import SOLVER_TABLEAUS, Tableau
from cosim.core.units import UnitError, parse_unit
from cosim.engines.codegen.c import RUNTIME as ENGINE_RUNTIME
from cosim.engines.constants import c_defines
from cosim.errors import CosimError
from fmu.importing.interface import SAMPLED_TOOL

__all__ = ["FmuSpec", "FmuVariable", "VariableTable", "build_fmu"]

RUNTIME = Path(__file__).parent / "c"
EVENT_TOLERANCE = 1e-10  # s: located events are bracketed to this (the master's default)
_BASE_UNITS = ("kg", "m", "s", "A", "K", "mol", "cd", "rad")


@dataclass
class FmuVariable:
    """One scalar variable; ``vr`` indexes the runtime's array of its type."""

    name: str
    vr: int
    type: str = "Real"  # Real, Integer, Boolean
    causality: str = "local"  # parameter, calculatedParameter, input, output, local, independent
    variability: str = "continuous"  # constant, fixed, tunable, discrete, continuous
    initial: str | None = None  # exact, approx, calculated
    start: Any = None
    unit: str | None = None
    description: str = ""
    derivative_of: str | None = None  # name of the state this Real is the derivative of
    size: int = 1  # FMI 3.0 only: a Float64 array of this many slots from ``vr`` on


@dataclass
class FmuSpec:
    """What ``build_fmu`` needs: the variables, the model's C functions, the structure."""

    model_name: str
    variables: list[FmuVariable]
    c_code: str
    states: list[str] = field(default_factory=list)  # state variable names, in state order
    n_event_indicators: int = 0
    #: FMI 3.0: the variable each event indicator is (ModelStructure's EventIndicator elements)
    event_indicators: list[str] = field(default_factory=list)
    dependencies: dict[str, list[str] | None] = field(default_factory=dict)  # output -> inputs/states
    initial_dependencies: dict[str, list[str]] = field(default_factory=dict)  # initial unknown -> inputs/params
    cs_substep: str | None = None  # name of the Real parameter holding doStep's RK4 sub-step
    description: str = ""
    guid: str = field(default_factory=lambda: "{" + str(uuid.uuid4()) + "}")
    generation_tool: str = "robot-cosim"
    extra_sources: dict[str, str] = field(default_factory=dict)
    #: (rows, cols): the Jacobian's row variables (derivatives, outputs) and column variables
    #: (states, inputs); ``c_code`` then defines model_jacobian(M, J), row-major
    jacobian: tuple[list[str], list[str]] | None = None
    #: DefaultExperiment's tolerance: the relative tolerance importers' variable-step solvers use by default
    tolerance: float | None = None
    #: the event units (an exported model's blocks with modes), for the C runtime: name, first mode
    #: (from the first mode variable, ``first_mode_vr``), modes, first indicator, first state, states;
    #: None: ``c_code`` gives model_event, one opaque unit (a hand-written model); an exporter's
    #: model without modes gives an empty list (its hooks are model_mode_updates, model_unit_apply)
    units: list[dict] | None = None
    first_mode_vr: int = 0
    #: the Runge-Kutta method of doStep's sub-steps (the diagram's solver)
    tableau: Tableau = field(default_factory=lambda: SOLVER_TABLEAUS["rk4"])
    #: the C defines of the model's algebraic loops (``fmu.exporting.loops.loop_defines``); None: none
    loop_defines: str | None = None
    #: s: how closely doStep locates its state events (an exporter gives its diagram's)
    event_tolerance: float = EVENT_TOLERANCE
    #: the times at which sources switch (a Step's t_step): ``c_code`` then defines
    #: model_time_events(M, te), and the earliest after the present is the next time event
    n_time_events: int = 0
    #: s: the period of a sampled model (``fmu.exporting.sampled``: no continuous states, its C
    #: defines model_sample(M), one hit); its DefaultExperiment's step. None: a continuous model
    sample_period: float | None = None
    #: co-simulation: outputs latched as a step ends (``fmu.exporting.latched``)
    latched_outputs: list[str] = field(default_factory=list)

    def variable(self, name: str) -> FmuVariable:
        return next(v for v in self.variables if v.name == name)


def quoteattr(text: str) -> str:
    """``xml.sax.saxutils.quoteattr``: the attribute value quoted and escaped."""
    from xml.sax.saxutils import quoteattr as quote  # lazy: it imports urllib.request (30 ms at every start)
    return quote(text)


def _sampled_annotation(spec: FmuSpec) -> str:
    """Our annotation of a sampled model: the period at which its outputs and states change, so
    that our importer runs it as a sampled block (``sample_time: P``) without being told."""
    return f'<Sampled period="{spec.sample_period!r}"/>'


class VariableTable:
    """An exported model's variables, numbered as they are declared (value reference = position),
    and the slot of each composed symbol that has a variable (``slot``: symbol -> value reference)."""

    def __init__(self) -> None:
        self.variables: list[FmuVariable] = []
        self.slot: dict[Any, int] = {}

    def add(self, var: FmuVariable, symbol: Any = None) -> FmuVariable:
        var.vr = len(self.variables)
        self.variables.append(var)
        if symbol is not None:
            self.slot[symbol] = var.vr
        return var

    def declare(self, parameters, states, inputs) -> list[FmuVariable]:
        """The tunable parameters (name, symbol, value, unit, description), a fixed start parameter
        ``x_start`` per state (name, symbol, start, unit) and the inputs (name, symbol, unit,
        description, start), in that order; the start parameters."""
        for name, symbol, value, unit, description in parameters:
            self.add(FmuVariable(name, 0, causality="parameter", variability="tunable", initial="exact", start=value,
                                 unit=unit, description=description), symbol)
        starts = []
        for name, _symbol, value, unit in states:
            base, _, index = name.partition("[")
            starts.append(self.add(FmuVariable(f"{base}_start" + (f"[{index}" if index else ""), 0,
                                               causality="parameter", variability="fixed", initial="exact",
                                               start=value, unit=unit, description=f"initial value of {name}")))
        for name, symbol, unit, description, value in inputs:
            self.add(FmuVariable(name, 0, causality="input", start=value, unit=unit, description=description), symbol)
        return starts


def _default_experiment(spec: FmuSpec) -> str:
    tolerance = "" if spec.tolerance is None else f' tolerance="{spec.tolerance!r}"'
    step = 0.001 if spec.sample_period is None else spec.sample_period
    return f'  <DefaultExperiment startTime="0.0" stopTime="10.0" stepSize="{step!r}"{tolerance}/>'


def _unit_definitions(units: set[str]) -> str:
    lines = ["  <UnitDefinitions>"]
    for unit in sorted(units):
        try:
            scale, dims = parse_unit(unit)
        except UnitError:
            lines.append(f"    <Unit name={quoteattr(unit)}/>")
            continue
        exps = " ".join(f'{b}="{e}"' for b, e in zip(_BASE_UNITS, dims) if e)
        factor = "" if scale == 1.0 else f' factor="{scale!r}"'
        base = f"<BaseUnit {exps}{factor}/>" if exps or factor else "<BaseUnit/>"
        lines.append(f"    <Unit name={quoteattr(unit)}>{base}</Unit>")
    lines.append("  </UnitDefinitions>")
    return "\n".join(lines)


def _is_initial_unknown(spec: FmuSpec, v: FmuVariable) -> bool:
    """What the standard lists under InitialUnknowns: calculated or approximate outputs, states
    and derivatives, and calculated parameters."""
    return bool((v.causality == "output" and v.initial in ("approx", "calculated"))
                or v.causality == "calculatedParameter"
                or (v.name in spec.states and v.initial in ("approx", "calculated"))
                or (v.derivative_of and v.initial in (None, "approx", "calculated")))


def model_description_xml(spec: FmuSpec, identifier: str, interfaces: tuple[str, ...]) -> str:
    """modelDescription.xml for FMI 2.0."""
    index = {v.name: i + 1 for i, v in enumerate(spec.variables)}
    n_states = len(spec.states)
    head = [
        '<?xml version="1.0" encoding="UTF-8"?>',
        f'<fmiModelDescription fmiVersion="2.0" modelName={quoteattr(spec.model_name)} guid="{spec.guid}"'
        f' description={quoteattr(spec.description)} generationTool={quoteattr(spec.generation_tool)}'
        f' variableNamingConvention="structured" numberOfEventIndicators="{spec.n_event_indicators}">',
    ]
    jac = ' providesDirectionalDerivative="true"' if spec.jacobian else ""
    if "me" in interfaces:
        head.append(f'  <ModelExchange modelIdentifier="{identifier}" canGetAndSetFMUstate="true"'
                    f' canSerializeFMUstate="true" completedIntegratorStepNotNeeded="false"{jac}/>')
    if "cs" in interfaces:
        # a continuous model follows its Real inputs' derivatives over a step (fmi2SetRealInputDerivatives)
        interpolates = ' canInterpolateInputs="true"' if spec.sample_period is None else ""
        head.append(f'  <CoSimulation modelIdentifier="{identifier}" canHandleVariableCommunicationStepSize="true"'
                    f'{interpolates} canGetAndSetFMUstate="true" canSerializeFMUstate="true"{jac}/>')
    units = {v.unit for v in spec.variables if v.unit}
    if units:
        head.append(_unit_definitions(units))
    head.append(_default_experiment(spec))
    if spec.sample_period is not None:
        head += ["  <VendorAnnotations>", f'    <Tool name="{SAMPLED_TOOL}">{_sampled_annotation(spec)}</Tool>',
                 "  </VendorAnnotations>"]
    body = ["  <ModelVariables>"]
    for v in spec.variables:
        attrs = f"name={quoteattr(v.name)} valueReference=\"{v.vr}\" causality=\"{v.causality}\""
        attrs += f' variability="{v.variability}"'
        if v.initial:
            attrs += f' initial="{v.initial}"'
        if v.description:
            attrs += f" description={quoteattr(v.description)}"
        inner = ""
        if v.start is not None:
            value = ("true" if v.start else "false") if v.type == "Boolean" else repr(v.start)
            inner += f' start="{value}"'
        if v.unit and v.type == "Real":
            inner += f" unit={quoteattr(v.unit)}"
        if v.derivative_of:
            inner += f' derivative="{index[v.derivative_of]}"'
        body.append(f"    <ScalarVariable {attrs}>\n      <{v.type}{inner}/>\n    </ScalarVariable>")
    body.append("  </ModelVariables>")

    def unknown(name: str) -> str:
        deps = spec.dependencies.get(name, None)
        dep = "" if deps is None else f' dependencies="{" ".join(str(i) for i in sorted(index[d] for d in deps))}"'
        return f'      <Unknown index="{index[name]}"{dep}/>'

    outputs = [v.name for v in spec.variables if v.causality == "output"]
    derivatives = [v.name for v in spec.variables if v.derivative_of]
    structure = ["  <ModelStructure>"]
    if outputs:
        structure += ["    <Outputs>", *map(unknown, outputs), "    </Outputs>"]
    if derivatives:
        structure += ["    <Derivatives>", *map(unknown, derivatives), "    </Derivatives>"]
    initial = [v.name for v in spec.variables if _is_initial_unknown(spec, v)]
    if initial:
        structure += ["    <InitialUnknowns>"]
        for n in initial:
            deps = spec.initial_dependencies.get(n)
            dep = "" if deps is None else f' dependencies="{" ".join(str(i) for i in sorted(index[d] for d in deps))}"'
            structure.append(f'      <Unknown index="{index[n]}"{dep}/>')
        structure += ["    </InitialUnknowns>"]
    structure.append("  </ModelStructure>")
    assert n_states == len(derivatives), "one derivative variable per state"
    return "\n".join([*head, *body, *structure, "</fmiModelDescription>"]) + "\n"


_FMI3_TYPES = {"Real": "Float64", "Integer": "Int32", "Boolean": "Boolean"}
_FMI3_BASES = {"Integer": 1_000_000, "Boolean": 2_000_000}
_FMI3_TIME_VR = 3_000_000


def _fmi3_vrs(spec: FmuSpec) -> dict[str, int]:
    reals = [v for v in spec.variables if v.type == "Real"]
    vrs = {v.name: k for k, v in enumerate(reals)}
    vrs.update({v.name: _FMI3_BASES[v.type] + v.vr for v in spec.variables if v.type != "Real"})
    return vrs


def _fmi3_start(v: FmuVariable) -> str:
    values = v.start if isinstance(v.start, (list, tuple)) else [v.start]
    if v.type == "Boolean":
        return " ".join("true" if x else "false" for x in values)
    return " ".join(repr(x) for x in values)


def model_description_xml_fmi3(spec: FmuSpec, identifier: str, interfaces: tuple[str, ...]) -> str:
    """modelDescription.xml for FMI 3.0."""
    if spec.n_event_indicators != len(spec.event_indicators):
        raise CosimError("FMI 3.0 builds name the variable of each event indicator (FmuSpec.event_indicators)")
    vrs = _fmi3_vrs(spec)
    lines = [
        '<?xml version="1.0" encoding="UTF-8"?>',
        f'<fmiModelDescription fmiVersion="3.0" modelName={quoteattr(spec.model_name)}'
        f' instantiationToken="{spec.guid}" description={quoteattr(spec.description)}'
        f' generationTool={quoteattr(spec.generation_tool)} variableNamingConvention="flat">',
    ]
    if "me" in interfaces:
        lines.append(f'  <ModelExchange modelIdentifier="{identifier}" canGetAndSetFMUState="true"'
                     ' canSerializeFMUState="true"/>')
    if "cs" in interfaces:
        fixed = "" if spec.sample_period is None else f' fixedInternalStepSize="{spec.sample_period!r}"'
        lines.append(f'  <CoSimulation modelIdentifier="{identifier}" canHandleVariableCommunicationStepSize="true"'
                     f' canGetAndSetFMUState="true" canSerializeFMUState="true"{fixed}/>')
    units = {v.unit for v in spec.variables if v.unit}
    if units:
        lines.append(_unit_definitions(units))
    lines.append(_default_experiment(spec))
    lines.append("  <ModelVariables>")
    lines.append(f'    <Float64 name="time" valueReference="{_FMI3_TIME_VR}" causality="independent"'
                 ' variability="continuous"/>')
    for v in spec.variables:
        attrs = f'name={quoteattr(v.name)} valueReference="{vrs[v.name]}" causality="{v.causality}"'
        attrs += f' variability="{v.variability}"'
        if v.initial:
            attrs += f' initial="{v.initial}"'
        if v.description:
            attrs += f" description={quoteattr(v.description)}"
        if v.start is not None:
            attrs += f' start="{_fmi3_start(v)}"'
        if v.unit and v.type == "Real":
            attrs += f" unit={quoteattr(v.unit)}"
        if v.derivative_of:
            attrs += f' derivative="{vrs[v.derivative_of]}"'
        tag = _FMI3_TYPES[v.type]
        if v.size > 1:
            lines.append(f'    <{tag} {attrs}>\n      <Dimension start="{v.size}"/>\n    </{tag}>')
        else:
            lines.append(f"    <{tag} {attrs}/>")
    lines.append("  </ModelVariables>")
    lines.append("  <ModelStructure>")
    for v in spec.variables:
        if v.causality == "output":
            deps = spec.dependencies.get(v.name)
            dep = "" if deps is None else f' dependencies="{" ".join(str(vrs[d]) for d in deps)}"'
            lines.append(f'    <Output valueReference="{vrs[v.name]}"{dep}/>')
    for v in spec.variables:
        if v.derivative_of:
            lines.append(f'    <ContinuousStateDerivative valueReference="{vrs[v.name]}"/>')
    for v in spec.variables:
        if _is_initial_unknown(spec, v):
            lines.append(f'    <InitialUnknown valueReference="{vrs[v.name]}"/>')
    lines += [f'    <EventIndicator valueReference="{vrs[name]}"/>' for name in spec.event_indicators]
    lines.append("  </ModelStructure>")
    if spec.sample_period is not None:
        lines += ["  <Annotations>", f'    <Annotation type="{SAMPLED_TOOL}">{_sampled_annotation(spec)}</Annotation>',
                  "  </Annotations>"]
    lines.append("</fmiModelDescription>")
    return "\n".join(lines) + "\n"


def model_source(spec: FmuSpec, fmi_version: int = 2) -> str:
    """The model's C file: the sizes and hooks, then the generic runtime."""
    counts = {t: max([v.vr + v.size for v in spec.variables if v.type == t], default=0)
              for t in ("Real", "Integer", "Boolean")}
    reals = [v for v in spec.variables if v.type == "Real"]
    if fmi_version == 2 and any(v.size != 1 for v in spec.variables):
        raise CosimError("array variables need FMI 3.0")
    by_name = {v.name: v for v in spec.variables}
    states = [str(by_name[s].vr) for s in spec.states]
    derivs = [str(v.vr) for s in spec.states for v in spec.variables if v.derivative_of == s]
    substep = by_name[spec.cs_substep].vr if spec.cs_substep else -1
    return "\n".join([
        f"/* {spec.model_name}: generated by {spec.generation_tool}; compile this file alone. */",
        f'#define MODEL_GUID "{spec.guid}"',
        f"#define N_REALS {counts['Real']}",
        f"#define N_INTEGERS {counts['Integer']}",
        f"#define N_BOOLEANS {counts['Boolean']}",
        f"#define N_STATES {len(spec.states)}",
        f"#define N_EVENT_INDICATORS {spec.n_event_indicators}",
        f"#define STATE_VRS {{{', '.join(states) or '0'}}}",
        f"#define DERIVATIVE_VRS {{{', '.join(derivs) or '0'}}}",
        f"#define CS_SUBSTEP_VR {substep}",
        f"#define N_F64_VARS {len(reals)}",
        f"#define F64_OFFSETS {{{', '.join(str(v.vr) for v in reals) or '0'}}}",
        f"#define F64_SIZES {{{', '.join(str(v.size) for v in reals) or '1'}}}",
        *_jacobian_defines(spec, by_name, fmi_version),
        "#if defined(__GNUC__) && !defined(__clang__)  /* a long function called rarely: compiled fast */",
        '#define JACOBIAN_FUNCTION __attribute__((optimize("O0")))',
        "#else",
        "#define JACOBIAN_FUNCTION",
        "#endif",
        *_runtime_defines(spec, counts["Real"]),
        *([] if spec.sample_period is None else [f"#define SAMPLE_PERIOD {spec.sample_period!r}"]),
        f'#include "fmi{fmi_version}_runtime.c"',
        "",
        spec.c_code,
        "",
    ])


def _runtime_defines(spec: FmuSpec, n_reals: int) -> list[str]:
    """The sizes, tables and constants the C runtime (cosim_runtime.c) reads: the event units, the
    inputs held over a step, the tableau."""
    inputs = [v.vr for v in spec.variables if v.causality == "input" and v.type == "Real"]
    latched = [spec.variable(name).vr for name in spec.latched_outputs]
    generated = spec.units is not None
    units = spec.units or [{"name": "model", "first_mode": 0, "n_modes": 0, "first_indicator": 0, "first_state": 0,
                            "n_states": len(spec.states)}]
    n_modes = [u["n_modes"] for u in units]
    tableau = spec.tableau
    n = len(tableau.b)

    def table(values) -> str:
        return "{" + ", ".join(str(v) for v in values) + "}"

    rows = ", ".join(table(repr(float(a)) for a in list(row) + [0.0] * (n - len(row))) for row in tableau.a)
    names = ", ".join('"' + u["name"].replace('"', "") + '"' for u in units)
    return [c_defines(), spec.loop_defines or "#define CR_NT 0",
            f"#define EVENT_TOLERANCE {float(spec.event_tolerance)!r}", f"#define CR_NTE {spec.n_time_events}",
            "#define CR_NX N_STATES", "#define CR_NZ N_EVENT_INDICATORS",
            f"#define CR_NH {len(inputs)}", f"#define CR_HELD_VRS {table(inputs or [0])}",
            f"#define CR_NL {len(latched)}", f"#define CR_LATCHED_VRS {table(latched or [0])}",
            f"#define CR_NS {0 if generated else n_reals}", f"#define CR_NM {max(1, sum(n_modes))}",
            f"#define CR_NB {len(units)}", f"#define CR_MAXM {max([1, *n_modes])}",
            f"#define CR_LOGW {3 + 2 * max([1, *n_modes])}", "#define CR_FMU_LOG_ROWS 64", f"#define CR_NSTAGES {n}",
            *(["#define CR_UNITS 1", f"#define CR_FIRST_MODE_VR {spec.first_mode_vr}"] if generated else []),
            f"static const int CR_UNIT_M[{len(units)}] = {table(u['first_mode'] for u in units)};",
            f"static const int CR_UNIT_NM[{len(units)}] = {table(n_modes)};",
            f"static const int CR_UNIT_Z[{len(units) + 1}] = "
            f"{table([*(u['first_indicator'] for u in units), spec.n_event_indicators])};",
            f"static const int CR_UNIT_X[{len(units)}] = {table(u['first_state'] for u in units)};",
            f"static const int CR_UNIT_NX[{len(units)}] = {table(u['n_states'] for u in units)};",
            f"static const char *unit_names[{len(units)}] = {{{names}}};",
            f"static const double CR_A[CR_NSTAGES][CR_NSTAGES] = {{{rows}}};",
            f"static const double CR_B[CR_NSTAGES] = {table(repr(float(b)) for b in tableau.b)};",
            f"static const double CR_C[CR_NSTAGES] = {table(repr(float(c)) for c in tableau.c)};"]


def _jacobian_defines(spec: FmuSpec, by_name: dict[str, FmuVariable], fmi_version: int) -> list[str]:
    if not spec.jacobian or fmi_version != 2:
        return []
    rows, cols = spec.jacobian
    return ["#define HAS_JACOBIAN 1",
            f"#define N_JAC_ROWS {len(rows)}", f"#define N_JAC_COLS {len(cols)}",
            f"#define JAC_ROW_VRS {{{', '.join(str(by_name[r].vr) for r in rows)}}}",
            f"#define JAC_COL_VRS {{{', '.join(str(by_name[c].vr) for c in cols)}}}"]


def build_fmu(spec: FmuSpec, out: str | Path, identifier: str | None = None,
              interfaces: tuple[str, ...] = ("me", "cs"), compiler: str = "gcc", fmi_version: int = 2) -> Path:
    """Write ``out`` (.fmu) with sources and a linux64 binary compiled now. Raises CosimError
    with the compiler's message when the C code does not build."""
    identifier = identifier or Path(out).stem.replace("-", "_").replace(".", "_")
    out = Path(out)
    with tempfile.TemporaryDirectory(prefix="cosim-build-") as tmp:
        root = Path(tmp)
        sources = root / "sources"
        binaries = root / "binaries" / ("linux64" if fmi_version == 2 else "x86_64-linux")
        sources.mkdir()
        binaries.mkdir(parents=True)
        headers = ("Functions.h", "FunctionTypes.h", "TypesPlatform.h" if fmi_version == 2 else "PlatformTypes.h")
        for name in ("_runtime.c", *headers):
            shutil.copy(RUNTIME / f"fmi{fmi_version}{name}", sources / f"fmi{fmi_version}{name}")
        shutil.copy(RUNTIME / "runtime_common.c", sources / "runtime_common.c")
        for name in ("cosim_runtime.h", "cosim_runtime.c"):  # the engines' C runtime, the same files
            shutil.copy(ENGINE_RUNTIME / name, sources / name)
        (sources / f"{identifier}.c").write_text(model_source(spec, fmi_version))
        for name, text in spec.extra_sources.items():
            (sources / name).write_text(text)
        describe = model_description_xml if fmi_version == 2 else model_description_xml_fmi3
        (root / "modelDescription.xml").write_text(describe(spec, identifier, interfaces))
        command = [compiler, "-shared", "-fPIC", "-O2", "-std=c99", "-fvisibility=default", "-o",
                   str(binaries / f"{identifier}.so"), str(sources / f"{identifier}.c"), "-lm"]
        done = subprocess.run(command, capture_output=True, text=True)
        if done.returncode != 0:
            raise CosimError(f"compiling {identifier}.c failed:\n{done.stderr.strip()}")
        out.parent.mkdir(parents=True, exist_ok=True)
        with zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED) as archive:
            for path in sorted(root.rglob("*")):
                if path.is_file():
                    archive.write(path, path.relative_to(root).as_posix())
    return out
