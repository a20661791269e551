"""A diagram as an SSP: every component an FMU (FMU blocks carry theirs; native continuous
blocks are exported, a group of them as one FMU, each other block as its own), every
connection between components an SSD connection of scalar connectors with their units, the
components' parameter values in ``resources/parameters.ssv`` bound at system level, and the
default experiment (t_end; the step in the annotations libcosim and we read). An output that a
sampled block reads and that feeds through from inputs that sampled blocks set is latched
(``fmu.exporting.latched``), so that no importer solves a loop that our master breaks at the
sampled block."""

from __future__ import annotations

import datetime
import math
import re
import tempfile
import zipfile
from pathlib import Path
from typing import TYPE_CHECKING

from cosim.core.diagram import BlockDiagram
from cosim.core.units import UnitError, parse_unit
from cosim.ssp.archive import DEFAULT_SSD, SspError
from cosim.ssp.documents import NS, schema_errors
from cosim.ssp.latching import sampled_readers
from cosim.version import __version__
from fmu.exporting.export import ExportError, export_fmu, fmu_ports
from fmu.exporting.sampled import sampled_period
from fmu.importing.archive import ZippedFmu
from fmu.importing.block import FmuBlock
from fmu.importing.interface import _INTEGER_TYPES, FmuInterface, read_interface

if TYPE_CHECKING:  # annotations only
    from lxml import etree

__all__ = ["export_ssp"]

COSIM_NS = "https://github.com/robot-cosim/ssp"  # our annotation (the step and solver of the diagram)
OSP_NS = "http://opensimulationplatform.com/SSP/OSPAnnotations"
#: OMSimulator's annotations (it matches the prefix ``oms`` literally; Model.cpp, getSystemType)
OMS_NS = "https://raw.githubusercontent.com/OpenModelica/OMSimulator/master/schema/oms.xsd"
_BASE = ("kg", "m", "s", "A", "K", "mol", "cd", "rad")
IMPLEMENTATIONS = {"any": "any", "me": "ModelExchange", "cs": "CoSimulation"}


def _e(prefix: str, local: str, parent: etree._Element, **attributes: str) -> etree._Element:
    from lxml import etree  # lazy: lxml only where an SSP is written or read
    element = etree.SubElement(parent, f"{{{NS.get(prefix, prefix)}}}{local}")
    for key, value in attributes.items():
        element.set(key, value)
    return element


def _number(value: float) -> str:
    return repr(float(value))


class _Component:
    def __init__(self, name: str, fmu: Path, implementation: str, blocks: list[str]) -> None:
        self.name, self.fmu, self.implementation, self.blocks = name, fmu, implementation, blocks
        self.connectors: list[tuple[str, str, str | None, tuple[str, str | None]]] = []  # name, kind, unit, type
        self.parameters: list[tuple[str, str, object]] = []  # name, type, value
        self.element: dict[tuple[str, str], list[str]] = {}  # (block, port) -> FMU variable names
        self.tolerance: str | None = None  # its DefaultExperiment's relative tolerance


def _exported_interface(fmu: Path) -> FmuInterface:
    return read_interface(ZippedFmu(fmu))


def _read_fmu(component: _Component, interface: FmuInterface, ports: dict[tuple[str, str], str] | None,
              block: FmuBlock | None) -> None:
    """The component's connectors, the FMU variables of each (block, port) and its parameters:
    the exported FMU's by ``ports``; an FMU block's as the block reads it, with the values it is given."""
    experiment = interface.description.defaultExperiment
    component.tolerance = getattr(experiment, "tolerance", None) if experiment is not None else None
    for port in (*interface.inputs, *interface.outputs):
        kind = "input" if port in interface.inputs else "output"
        for v in port.variables:
            component.connectors.append((v.name, kind, getattr(v, "unit", None) or port.unit, _connector_type(v)))
        names = [v.name for v in port.variables]
        if block is not None:
            component.element[(block.name, port.name)] = names
    if ports is not None:
        by_port = {p.name: [v.name for v in p.variables] for p in (*interface.inputs, *interface.outputs)}
        for key, fmu_port in ports.items():
            component.element[key] = by_port[fmu_port]
    given = block.params if block is not None else None
    for v in interface.description.modelVariables:
        # an FMU block's inputs given start values (as OMSimulator's SSVs give them) keep them
        settable = v.causality == "parameter" or (v.causality == "input" and given is not None)
        if not settable or v.variability == "constant" or v.initial == "calculated":
            continue
        if given is not None and v.name not in given:
            continue
        value = given[v.name] if given is not None else v.start
        if v.type in ("Real", "Float64"):
            component.parameters.append((v.name, "Real", float(value)))
        elif v.type in ("Integer", "Int32"):
            component.parameters.append((v.name, "Integer", int(value)))
        elif v.type == "Boolean":
            component.parameters.append((v.name, "Boolean", value in (True, "true", "1", 1)))


def _connector_type(variable) -> tuple[str, str | None]:
    """The SSP connector type of an FMU variable (FMI 2.0 and 3.0 type names) and, for an
    enumeration, its type's name: a connector typed Real on an Integer variable is one that
    OMSimulator cannot read ('Unknown signal')."""
    if variable.type == "Enumeration":
        declared = getattr(variable, "declaredType", None)
        return ("Enumeration", declared.name) if declared is not None else ("Integer", None)
    if variable.type in _INTEGER_TYPES:
        return "Integer", None
    if variable.type in ("Boolean", "String"):
        return variable.type, None
    return "Real", None


def _units(components: list[_Component]) -> dict[str, tuple[float, tuple[int, ...]]]:
    units = {}
    for c in components:
        for _, _, unit, _ in c.connectors:
            if unit and unit not in units:
                try:
                    units[unit] = parse_unit(unit)
                except UnitError:
                    pass  # an unknown unit is named on the connector but not converted
    return units


def _ssd(diagram: BlockDiagram, components: list[_Component], version: str,
         oms_max_step: float | None) -> etree._Element:
    from lxml import etree  # lazy: lxml only where an SSP is written or read
    root = etree.Element(f"{{{NS['ssd']}}}SystemStructureDescription",
                         nsmap={"ssd": NS["ssd"], "ssc": NS["ssc"], "ssv": NS["ssv"], "cosim": COSIM_NS,
                                "osp": OSP_NS, "oms": OMS_NS})
    root.set("version", version)
    root.set("name", diagram.name)
    root.set("generationTool", f"robot-cosim {__version__}")
    root.set("generationDateAndTime", datetime.datetime.now(datetime.UTC).strftime("%Y-%m-%dT%H:%M:%SZ"))
    system = _e("ssd", "System", root, name=diagram.name)
    bindings = _e("ssd", "ParameterBindings", system)
    _e("ssd", "ParameterBinding", bindings, source="resources/parameters.ssv")
    elements = _e("ssd", "Elements", system)
    units = _units(components)
    for c in components:
        element = _e("ssd", "Component", elements, name=c.name, type="application/x-fmu-sharedlibrary",
                     source=f"resources/{c.fmu.name}")
        if c.implementation != "any":
            element.set("implementation", c.implementation)
        connectors = _e("ssd", "Connectors", element)
        for name, kind, unit, (kind_of_value, enumeration) in c.connectors:
            connector = _e("ssd", "Connector", connectors, name=name, kind=kind)
            typed = _e("ssc", kind_of_value, connector)
            if kind_of_value == "Enumeration":
                typed.set("name", enumeration)
            elif kind_of_value == "Real" and unit in units:
                typed.set("unit", unit)
    connections = _e("ssd", "Connections", system)
    owner = {b: c for c in components for b in c.blocks}
    for link in diagram.connections:
        source, target = owner[link.source.block], owner[link.target.block]
        if source is target:
            continue
        starts = source.element[(link.source.block, link.source.port)]
        ends = target.element[(link.target.block, link.target.port)]
        if link.source.index is not None:
            starts = [starts[link.source.index]]
        if link.target.index is not None:
            ends = [ends[link.target.index]]
        for start, end in zip(starts, ends):
            _e("ssd", "Connection", connections, startElement=source.name, startConnector=start,
               endElement=target.name, endConnector=end)
    if not len(connections):  # the schema's Connections holds one Connection or more: none, no element
        system.remove(connections)
    _oms_system_annotation(system, components, diagram.simulation.step, oms_max_step)
    if units:
        declared = _e("ssd", "Units", root)
        for name, (factor, dims) in units.items():
            unit = _e("ssc", "Unit", declared, name=name)
            base = _e("ssc", "BaseUnit", unit)
            for b, d in zip(_BASE, dims):
                if d:
                    base.set(b, str(int(d)))
            if factor != 1.0:
                base.set("factor", _number(factor))
    sim = diagram.simulation
    experiment = _e("ssd", "DefaultExperiment", root, startTime="0.0", stopTime=_number(sim.t_end))
    annotations = _e("ssd", "Annotations", experiment)
    ours = _e("ssc", "Annotation", annotations, type="org.robot-cosim.simulation")
    _e(COSIM_NS, "FixedStep", ours, step=_number(sim.step), solver=sim.solver)
    osp = _e("ssc", "Annotation", annotations, type="com.opensimulationplatform")
    _e(OSP_NS, "FixedStepAlgorithm", _e(OSP_NS, "Algorithm", osp), baseStepSize=_number(sim.step))
    return root


def _oms_system_annotation(system: etree._Element, components: list[_Component], step: float,
                           max_step: float | None) -> None:
    """OMSimulator's system kind, which it reads from its own annotation only (the first of the
    system's): model-exchange components in a strongly coupled system under CVODE at the FMUs'
    tolerance (their DefaultExperiment's; the strictest); otherwise a weakly coupled one stepped
    at our step. OMSimulator's strongly coupled system passes values between its FMUs only at the
    end of each of its steps (its CVODE right-hand side sets states and reads derivatives, the
    inputs stay as last set: SystemSC.cpp, v3.0), so its maximum step is a coupling step, and an
    event whose indicator reads an input is found on that grid: ``max_step`` (default a tenth of
    ours) bounds both. Measured on the paper: 1.2e-6 m in c at our step, 1.3e-7 m at a tenth."""
    annotation = _e("ssc", "Annotation", _e("ssd", "Annotations", system), type="org.openmodelica")
    information = _e(OMS_NS, "SimulationInformation", _e(OMS_NS, "Annotations", annotation))
    tolerances = [float(c.tolerance) for c in components if c.tolerance]
    tolerance = _number(min(tolerances, default=1e-10))  # (as our exported FMUs with events state it)
    if components and all(c.implementation == "ModelExchange" for c in components):
        largest = max_step if max_step is not None else step / 10
        _e(OMS_NS, "VariableStepSolver", information, description="cvode", relativeTolerance=tolerance,
           minimumStepSize="1e-12", maximumStepSize=_number(largest),
           initialStepSize=_number(min(largest, 1e-6)))
    else:
        _e(OMS_NS, "FixedStepMaster", information, description="oms-ma", stepSize=_number(step),
           relativeTolerance=tolerance)


def _ssv(components: list[_Component], version: str) -> etree._Element:
    from lxml import etree  # lazy: lxml only where an SSP is written or read
    root = etree.Element(f"{{{NS['ssv']}}}ParameterSet", nsmap={"ssv": NS["ssv"]})
    root.set("version", version)
    root.set("name", "parameters")
    parameters = _e("ssv", "Parameters", root)
    for c in components:
        for name, kind, value in c.parameters:
            p = _e("ssv", "Parameter", parameters, name=f"{c.name}.{name}")
            text = _number(value) if kind == "Real" else ("true" if value is True else "false") \
                if kind == "Boolean" else str(value)
            _e("ssv", kind, p, value=text)
    return root


def _sampled_components(diagram: BlockDiagram, order: list[str], groups: dict[str, list[str]]) -> list[str]:
    """The components whose blocks run sampled (exported as co-simulation FMUs of their period)."""
    found = []
    for key in order:
        if key in diagram.blocks and isinstance(diagram.blocks[key], FmuBlock):
            continue
        try:
            if sampled_period(diagram, groups.get(key, [key])) is not None:
                found.append(key)
        except ExportError as exc:
            raise SspError(f"component '{key}': {exc}") from None
    return found


def export_ssp(diagram: BlockDiagram, out: str | Path, groups: dict[str, list[str]] | None = None,
               fmi_version: int = 2, implementation: str | None = None, ssp_version: str = "1.0",
               oms_max_step: float | None = None) -> Path:
    """Write ``out`` (.ssp). ``groups`` maps a component name to the native blocks exported
    together as one FMU; every other native block is a component of its own. ``implementation``
    (me, cs, any) is what the SSD asks importers to run the exported FMUs as (each has both;
    default me, cs where a component is sampled: those are co-simulation FMUs only).
    ``oms_max_step`` [s]: the maximum step OMSimulator's annotation gives a model-exchange
    system, which is also the step at which OMSimulator passes values between FMUs (default a
    tenth of the diagram's step). Raises SspError naming the block that cannot be exported."""
    from lxml import etree  # lazy: lxml only where an SSP is written or read
    if oms_max_step is not None and not (oms_max_step > 0 and math.isfinite(oms_max_step)):
        raise SspError(f"oms_max_step={oms_max_step}: expected a step > 0 [s]")
    if implementation is not None and implementation not in IMPLEMENTATIONS:
        raise SspError(f"implementation '{implementation}': expected one of {', '.join(IMPLEMENTATIONS)}")
    if ssp_version not in ("1.0", "2.0"):
        raise SspError(f"SSP version '{ssp_version}': 1.0 or 2.0")
    groups = dict(groups or {})
    grouped = {b: g for g, blocks in groups.items() for b in blocks}
    for name, blocks in groups.items():
        for b in blocks:
            if b not in diagram.blocks:
                raise SspError(f"group '{name}': the diagram has no block '{b}'")
            if isinstance(diagram.blocks[b], FmuBlock):
                raise SspError(f"group '{name}': block '{b}' is an FMU; it is a component of its own")
    order = []
    for name in diagram.blocks:  # as the diagram declares them (its evaluation order puts loops together)
        key = grouped.get(name, name)
        if key not in order:
            order.append(key)
    for key in order:
        if not re.fullmatch(r"[A-Za-z_]\w*", key):
            raise SspError(f"component name '{key}' is not an identifier")
    sampled = _sampled_components(diagram, order, groups)
    if implementation is None:
        implementation = "cs" if sampled else "me"
    if implementation == "me" and sampled:
        raise SspError(f"component{'s' * (len(sampled) > 1)} {', '.join(sampled)} run{'s' * (len(sampled) == 1)} "
                       "sampled (co-simulation FMUs only): export with implementation cs (--implementation cs)")
    sampled_blocks = {b for b, block in diagram.blocks.items() if block.sample_time.kind == "discrete"}
    out = Path(out)
    with tempfile.TemporaryDirectory(prefix="cosim-ssp-export-") as folder:
        resources = Path(folder) / "resources"
        resources.mkdir()
        components = []
        for key in order:
            if key in diagram.blocks and isinstance(diagram.blocks[key], FmuBlock):
                block = diagram.blocks[key]
                fmu = resources / f"{key}.fmu"
                fmu.write_bytes(block.archive.path.read_bytes())
                c = _Component(key, fmu, IMPLEMENTATIONS[block.kind], [key])
                _read_fmu(c, block.fmu_interface, None, block)
            else:
                names = groups.get(key, [key])
                fmu = resources / f"{key}.fmu"
                # what a sampled block reads that feeds through from its output: latched (co-simulation)
                latched = [] if key in sampled or not sampled_blocks else \
                    sampled_readers(diagram, names, sampled_blocks)
                try:
                    export_fmu(diagram, names, fmu, fmi_version=fmi_version, latched_outputs=latched)
                except ExportError as exc:
                    raise SspError(f"component '{key}' (blocks {', '.join(names)}): {exc}") from None
                interface = _exported_interface(fmu)
                cs_only = key in sampled or interface.description.modelExchange is None
                c = _Component(key, fmu, IMPLEMENTATIONS["cs" if cs_only else implementation], names)
                _read_fmu(c, interface, fmu_ports(diagram, names), None)
            components.append(c)
        ssd, ssv = _ssd(diagram, components, ssp_version, oms_max_step), _ssv(components, ssp_version)
        for root, name in ((ssd, DEFAULT_SSD), (ssv, "resources/parameters.ssv")):
            errors = schema_errors(root, name)
            if errors:  # ours to fix: what we write must validate
                raise SspError("the SSP written does not validate:\n  " + "\n  ".join(errors[:3]))
        with zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED) as archive:
            archive.writestr(DEFAULT_SSD, etree.tostring(ssd, xml_declaration=True, encoding="UTF-8",
                                                         pretty_print=True))
            archive.writestr("resources/parameters.ssv", etree.tostring(ssv, xml_declaration=True,
                                                                        encoding="UTF-8", pretty_print=True))
            for c in components:
                archive.write(c.fmu, f"resources/{c.fmu.name}")
    return out
