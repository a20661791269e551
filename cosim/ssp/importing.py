"""An SSP as a YAML diagram: every FMU component a ``type: fmu`` block (its FMU copied beside
the diagram), every link a connection between FMU ports (a ``LinearTransformation`` block
between them where the link transforms or converts units), the parameter bindings' values as
the blocks' ``params``, the default experiment as ``simulation``. ``cosim run system.ssp``
runs exactly this diagram."""

from __future__ import annotations

import math
import re
import shutil
from pathlib import Path
from typing import Any

from cosim.core.units import UnitError, parse_unit
from cosim.ssp.archive import DEFAULT_SSD, SspArchive, SspError
from cosim.ssp.system import Component, Quantity, SystemStructure, read_system
from fmu.importing.archive import FmuError, ZippedFmu
from fmu.importing.interface import FmuInterface, read_interface, unique_identifier

__all__ = ["import_ssp", "ssp_diagram"]

_INTERFACE = {"ModelExchange": "me", "CoSimulation": "cs"}


class _Component:
    """A component with its FMU's ports: which port element each connector is."""

    def __init__(self, component: Component, block: str, interface: FmuInterface) -> None:
        self.component, self.block, self.interface = component, block, interface
        self.element: dict[str, str] = {}
        for port in (*interface.inputs, *interface.outputs):
            for i, variable in enumerate(port.variables):
                self.element[variable.name] = port.name if port.size == 1 else f"{port.name}[{i}]"

    def endpoint(self, connector: str, where: str) -> str:
        if connector not in self.element:
            kind = ("an FMU variable that is not an input or output port"
                    if connector in self.interface.variables else "not a variable of the FMU")
            raise SspError(f"{where}: connector '{connector}' of component '{self.component.dotted}' is {kind} "
                           f"({self.component.fmu.name})")
        return f"{self.block}.{self.element[connector]}"


def _converted(value: Quantity, variable: Any, units: dict, where: str) -> float:
    target = getattr(variable, "unit", None) or (variable.declaredType.unit if variable.declaredType else None)
    if not target or target == value.unit:
        return value.value

    def si(unit: str) -> tuple[float, float, tuple]:
        if unit in units:
            return units[unit]
        try:  # ('[m]': a unit in brackets, as the SSVs OMSimulator's test suite carries write it)
            factor, dims = parse_unit(unit[1:-1] if unit.startswith("[") and unit.endswith("]") else unit)
        except UnitError:
            raise SspError(f"{where}: unit '{value.unit}' cannot be converted to '{target}' "
                           f"(define both in the SSD's Units)") from None
        return factor, 0.0, tuple(float(d) for d in dims)

    (fs, os_, es), (ft, ot, et) = si(value.unit), si(target)
    if tuple(es) != tuple(et):
        raise SspError(f"{where}: a value in '{value.unit}' for '{variable.name}', whose unit is '{target}'")
    return (fs * value.value + os_ - ot) / ft


def ssp_diagram(system: SystemStructure, fmu_paths: dict[str, str], source: str,
                require_step: bool = True) -> dict[str, Any]:
    """The diagram (as the YAML mapping) of ``system``; ``fmu_paths`` maps each component's
    dotted path to the FMU path written in its block. Without a step in the SSD or the FMUs'
    default experiments, an error, or with ``require_step=False`` a diagram without
    ``simulation.step`` (for ``cosim.load``, whose overrides may give it)."""
    if system.start_time != 0.0:
        raise SspError(f"{source}: DefaultExperiment startTime={system.start_time:g}: the master starts at t = 0")
    taken: set[str] = set()
    components: dict[str, _Component] = {}
    blocks: dict[str, Any] = {}
    interfaces: dict[Path, FmuInterface] = {}  # an FMU several components share is read once
    for c in system.components:
        block = unique_identifier(c.dotted.replace(".", "__"), taken)
        if c.fmu not in interfaces:
            try:
                interfaces[c.fmu] = read_interface(ZippedFmu(c.fmu))
            except FmuError as exc:
                raise SspError(f"{c.where}: component '{c.dotted}': {exc}") from None
        interface = interfaces[c.fmu]
        components[c.dotted] = _Component(c, block, interface)
        params = {}
        for name, value in c.start_values.items():
            where = c.value_origin[name]
            if name not in interface.variables:
                raise SspError(f"{where}: parameter '{name}': component '{c.dotted}' "
                               f"({c.fmu.name}) has no such variable")
            variable = interface.variables[name]
            ok, why = interface.settable(variable)
            if not ok:
                raise SspError(f"{where}: parameter '{name}' of component '{c.dotted}' cannot be set: it {why}")
            params[name] = _converted(value, variable, system.units, where) if isinstance(value, Quantity) \
                else value
        spec: dict[str, Any] = {"type": "fmu", "path": fmu_paths[c.dotted]}
        spec["interface"] = _interface(c, interface)
        if params:
            spec["params"] = params
        blocks[block] = spec
    for dotted, (value, _where) in system.connector_values.items():
        # a system connector no component drives holds its bound value (or 0.0) throughout: a
        # constant source, recorded as OMSimulator records it (a system of no FMUs runs too)
        name = unique_identifier(dotted.replace(".", "__"), taken)
        blocks[name] = {"type": "Constant", "params": {"value": value},
                        "description": f"system connector {dotted}"}
    connections = []
    for link in system.links:
        source_c, target_c = components[link.source[0].dotted], components[link.target[0].dotted]
        start = source_c.endpoint(link.source[1], link.where)
        end = target_c.endpoint(link.target[1], link.where)
        if link.factor == 1.0 and link.offset == 0.0:
            connections.append([start, end])
            continue
        name = unique_identifier(f"{end.replace('.', '_').replace('[', '_').rstrip(']')}_transform", taken)
        blocks[name] = {"type": "LinearTransformation", "params": {"factor": link.factor, "offset": link.offset}}
        connections += [[start, f"{name}.u"], [f"{name}.y", end]]
    step = system.step or _fmu_step(components)
    if step is None and require_step:
        raise SspError(f"{source}: the SSD gives no step size (no fixed-step annotation) and no FMU a "
                       "DefaultExperiment stepSize: give one with --set simulation.step=... (cosim run), or write it "
                       "into the imported diagram")
    for spec in blocks.values():
        if spec.get("type") == "fmu" and spec.get("interface") == "cs":
            spec["direct_feedthrough"] = False  # all stepped from the inputs at t_k (Jacobi), as libcosim does
    stop = system.stop_time if system.stop_time is not None else 1.0  # FMI's and SSP's default
    simulation: dict[str, Any] = {"t_end": stop, "step": step, "solver": "rk4"}
    if step is None:
        del simulation["step"]
    return {
        "diagram": re.sub(r"\W", "_", system.name or "ssp"),
        "description": f"imported from {source} (SSP {system.version}) by cosim import-ssp",
        "blocks": blocks,
        "connections": connections,
        "simulation": simulation,
    }


def _interface(c: Component, interface: FmuInterface) -> str:
    """ModelExchange: the master integrates it with everything else; CoSimulation and any: a
    co-simulation unit stepped once per communication step (what libcosim and FMPy do)."""
    wanted = _INTERFACE.get(c.implementation, "cs")
    if wanted not in interface.identifiers:
        if c.implementation != "any":
            raise SspError(f"{c.where}: component '{c.dotted}' asks for {c.implementation}, which "
                           f"{c.fmu.name} does not offer")
        wanted = next(iter(interface.identifiers))
    return wanted


def _fmu_step(components: dict[str, _Component]) -> float | None:
    experiments = [c.interface.description.defaultExperiment for c in components.values()]
    steps = [float(e.stepSize) for e in experiments if e is not None and e.stepSize]
    return min(steps) if steps else None


def import_ssp(ssp: str | Path, out: str | Path, ssd: str = DEFAULT_SSD, require_step: bool = True) -> Path:
    """Write the YAML diagram ``out`` of the SSP ``ssp`` and its FMUs into ``<out's folder>/fmus``;
    returns ``out``. An SSP that gives no communication step is an error unless ``require_step``
    is false (the diagram then has no ``simulation.step``). Raises SspError naming the file inside
    the archive and the line."""
    import yaml  # lazy: PyYAML (15 ms) only where a document is read or written
    out = Path(out)
    with SspArchive(ssp) as archive:
        system = read_system(archive, ssd)
        folder = out.parent / "fmus"
        folder.mkdir(parents=True, exist_ok=True)
        copied: dict[Path, str] = {}
        paths = {}
        taken: set[str] = set()
        for c in system.components:
            if c.fmu not in copied:
                name = unique_identifier(c.fmu.stem, taken) + ".fmu"
                shutil.copyfile(c.fmu, folder / name)
                copied[c.fmu] = f"fmus/{name}"
            paths[c.dotted] = copied[c.fmu]
        data = ssp_diagram(system, paths, str(ssp), require_step)
    if not all(math.isfinite(v) for v in (data["simulation"]["t_end"], data["simulation"].get("step", 1.0))):
        raise SspError(f"{ssp}: the default experiment's stop time or step is not finite")
    out.write_text(yaml.safe_dump(data, sort_keys=False, default_flow_style=None, width=100), encoding="utf-8")
    return out
