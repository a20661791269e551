"""An SSP's system structure, read and flattened: the FMU components of every nested system,
the signal links between component connectors (through any system-level connectors, with
their linear transformations and unit conversions composed), the start values the parameter
bindings give (SSV sets, SSM mappings, precedence as SSP 1.0/2.0 section 5.3.5 says) and the
default experiment. What a fixed-step co-simulation cannot honour is refused by element name
and file line, never ignored."""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from cosim.ssp.archive import DEFAULT_SSD, SspArchive, SspError
from cosim.ssp.documents import NS, parse_document, validate_document

if TYPE_CHECKING:  # annotations only
    from lxml import etree

__all__ = ["Component", "Link", "Quantity", "SystemStructure", "read_system"]

FMU_TYPE = "application/x-fmu-sharedlibrary"
_BASE = ("kg", "m", "s", "A", "K", "mol", "cd", "rad")
_REAL = {"Real", "Float64", "Float32"}
_INTEGER = {"Integer", "Int8", "UInt8", "Int16", "UInt16", "Int32", "UInt32", "Int64", "UInt64"}
_UNSUPPORTED_TRANSFORMS = {"MapTransformation", "EnumerationMappingTransformation"}
Node = tuple[tuple[str, ...], str]  # (path of the owning component or system, connector name)


@dataclass(frozen=True)
class Quantity:
    """A parameter value with the unit its SSV gives (converted to the variable's unit on import)."""

    value: float
    unit: str


@dataclass
class Connector:
    name: str
    kind: str
    type: str
    unit: str | None
    where: str


@dataclass
class Component:
    """An FMU component; ``path`` is its place in the system hierarchy (top system excluded)."""

    path: tuple[str, ...]
    fmu: Path
    implementation: str
    connectors: dict[str, Connector]
    where: str
    start_values: dict[str, Any] = field(default_factory=dict)
    value_origin: dict[str, str] = field(default_factory=dict)

    @property
    def dotted(self) -> str:
        return ".".join(self.path)


@dataclass
class Link:
    """Data flow from ``source`` (a component output) to ``target`` (a component input):
    target = factor * source + offset."""

    source: tuple[Component, str]
    target: tuple[Component, str]
    factor: float
    offset: float
    where: str


@dataclass
class SystemStructure:
    name: str
    version: str
    components: list[Component]
    links: list[Link]
    start_time: float
    stop_time: float | None
    step: float | None
    units: dict[str, tuple[float, float, tuple[float, ...]]]
    #: the value of each system connector that no component output drives (dotted path ->
    #: (value, where it comes from)): bound by a parameter set, carried from a system connector
    #: that is, or 0.0 (a Real's default start); OMSimulator records them, so do we
    connector_values: dict[str, tuple[float, str]] = field(default_factory=dict)


def _q(prefix: str, name: str) -> str:
    return f"{{{NS[prefix]}}}{name}"


def _local(element: etree._Element) -> str:
    from lxml import etree  # lazy: lxml only where an SSP is written or read
    return etree.QName(element).localname


def _float(element: etree._Element, attribute: str, default: float, where: str) -> float:
    text = element.get(attribute)
    if text is None:
        return default
    try:
        return float(text)
    except ValueError:
        raise SspError(f"{where}:{element.sourceline}: {attribute}='{text}' is not a number") from None


def _transformed(value: Any, factor: float, offset: float) -> Any:
    """SSP's linear transformation, factor value + offset (a Quantity keeps its unit)."""
    if isinstance(value, Quantity):
        return Quantity(factor * value.value + offset, value.unit)
    return factor * value + offset


class _Reader:
    def __init__(self, archive: SspArchive, ssd: Path) -> None:
        self.archive = archive
        self.ssd = ssd
        self.label = archive.label(ssd)
        self.units: dict[str, tuple[float, float, tuple[float, ...]]] = {}
        self.components: dict[tuple[str, ...], Component] = {}
        self.system_connectors: dict[Node, Connector] = {}
        self.drivers: dict[Node, tuple[Node, float, float, bool, str]] = {}
        #: component variables given their value through a connection from a system connector:
        #: the connection decides them, a value given to them directly does not (OMSimulator's rule)
        self.through_connections: set[Node] = set()
        self.bindings: list[tuple[int, int, tuple[str, ...], etree._Element, Path]] = []
        self.bound: dict[Node, tuple[Any, str]] = {}  # system connectors given a value

    def at(self, element: etree._Element, label: str | None = None) -> str:
        return f"{label or self.label}:{element.sourceline}"

    def refuse(self, element: etree._Element, why: str, label: str | None = None) -> SspError:
        return SspError(f"{self.at(element, label)}: {_local(element)} is not supported: {why}")

    # -- the document ------------------------------------------------------------------------
    def read(self) -> SystemStructure:
        root = parse_document(self.ssd, self.label)
        validate_document(root, self.label)
        for unit in root.iterfind("ssd:Units/ssc:Unit", NS):
            base = unit.find("ssc:BaseUnit", NS)
            where = self.at(unit)
            exps = tuple(_float(base, b, 0.0, where) for b in _BASE) if base is not None else (0.0,) * 8
            factor = _float(base, "factor", 1.0, where) if base is not None else 1.0
            offset = _float(base, "offset", 0.0, where) if base is not None else 0.0
            self.units[unit.get("name")] = (factor, offset, exps)
        system = root.find("ssd:System", NS)
        self._system(system, (), 0)
        links = self._links()
        self._apply_bindings()
        start, stop, step = self._experiment(root, system)
        return SystemStructure(root.get("name") or system.get("name"), root.get("version"),
                               list(self.components.values()), links, start, stop, step, self.units,
                               self._connector_values())

    def _connector_values(self) -> dict[str, tuple[float, str]]:
        values = {}
        for node, connector in self.system_connectors.items():
            sources = [source for source, *_ in self._upstream(node)]
            if connector.type not in ("Real", "Integer", "Boolean", "Enumeration") or \
                    any(source[0] in self.components for source in sources):
                continue  # a component drives it: the component's signal, not a constant
            value, where = 0.0, connector.where
            for source in (node, *sources):
                if source in self.bound:
                    given, where = self.bound[source]
                    value = self._carried(source, node, given)
                    break
            magnitude = value.value if isinstance(value, Quantity) else value
            if isinstance(magnitude, (bool, int, float)):
                values[".".join((*node[0], node[1]))] = (float(magnitude), where)
        return values

    def _connectors(self, element: etree._Element) -> dict[str, Connector]:
        from lxml import etree  # lazy: lxml only where an SSP is written or read
        found = {}
        for c in element.iterfind("ssd:Connectors/ssd:Connector", NS):
            typed = next((t for t in c if etree.QName(t).namespace == NS["ssc"]), None)
            kind = _local(typed) if typed is not None else "Real"
            unit = typed.get("unit") if typed is not None else None
            found[c.get("name")] = Connector(c.get("name"), c.get("kind"), kind, unit, self.at(c))
        return found

    def _system(self, system: etree._Element, path: tuple[str, ...], depth: int) -> None:
        for child in system:
            name = _local(child)
            if name == "SignalDictionaries":
                raise self.refuse(child, "signal dictionaries (bus signals) have no counterpart in the master")
        for name, connector in self._connectors(system).items():
            self.system_connectors[(path, name)] = connector
        self._collect_bindings(system, path, depth)
        elements = system.find("ssd:Elements", NS)
        for element in elements if elements is not None else ():
            kind = _local(element)
            child_path = (*path, element.get("name"))
            if kind == "System":
                self._system(element, child_path, depth + 1)
            elif kind == "Component":
                self._component(element, child_path, depth + 1)
            else:
                raise self.refuse(element, "only FMU components and systems are run")
        connections = system.find("ssd:Connections", NS)
        for connection in connections if connections is not None else ():
            self._connection(connection, path)

    def _component(self, element: etree._Element, path: tuple[str, ...], depth: int) -> None:
        kind = element.get("type") or FMU_TYPE
        where = self.at(element)
        if kind != FMU_TYPE:
            raise self.refuse(element, f"component '{element.get('name')}' has type '{kind}'; only FMUs "
                                       f"({FMU_TYPE}) are run")
        implementation = element.get("implementation", "any")
        if implementation not in ("any", "ModelExchange", "CoSimulation"):
            raise self.refuse(element, f"component '{element.get('name')}': implementation '{implementation}'")
        source = element.get("source")
        if not source.lower().endswith(".fmu"):
            raise self.refuse(element, f"component '{element.get('name')}': source '{source}' is not an .fmu")
        fmu = self.archive.resolve(source, self.ssd, where)
        self.components[path] = Component(path, fmu, implementation, self._connectors(element), where)
        self._collect_bindings(element, path, depth)

    def _connection(self, connection: etree._Element, path: tuple[str, ...]) -> None:
        where = self.at(connection)
        nodes = []
        for end in ("start", "end"):
            # (an empty or absent element: the enclosing system's own connector, as OMSimulator writes it)
            element, connector = connection.get(f"{end}Element") or None, connection.get(f"{end}Connector")
            owner = path if element is None else (*path, element)
            if element is not None and owner not in self.components and not any(
                    node[0] == owner for node in self.system_connectors):
                raise SspError(f"{where}: connection {self._text(connection)}: no element '{element}' "
                               f"in system '{'.'.join(path) or 'top'}'")
            declared = (self.components[owner].connectors if owner in self.components else
                        {n: c for (p, n), c in self.system_connectors.items() if p == owner})
            if connector not in declared:
                raise SspError(f"{where}: connection {self._text(connection)}: '{element or 'the system'}' "
                               f"has no connector '{connector}'")
            nodes.append((owner, connector, declared[connector], element is None))
        factor, offset = 1.0, 0.0
        for t in connection:
            name = _local(t)
            if name == "LinearTransformation":
                factor, offset = _float(t, "factor", 1.0, self.label), _float(t, "offset", 0.0, self.label)
            elif name in _UNSUPPORTED_TRANSFORMS or name.endswith("MappingTransformation"):
                raise self.refuse(t, "only linear transformations are applied to connections")
        for c in connection.iterfind(".//ssd:Connection", NS):
            raise self.refuse(c, "nested connections")
        start, end = nodes
        if self._is_source(*start[2:]) and not self._is_source(*end[2:]):
            source, target = start, end
        elif self._is_source(*end[2:]) and not self._is_source(*start[2:]):
            source, target = end, start
        else:
            raise SspError(f"{where}: connection {self._text(connection)} joins a "
                           f"{start[2].kind} and a {end[2].kind} connector: no direction of data flow")
        for node in (source, target):
            if node[2].type in ("String", "Binary", "Clock"):
                raise SspError(f"{where}: connection {self._text(connection)}: {node[2].type} connectors "
                               "cannot be connected in the master")
        suppress = connection.get("suppressUnitConversion", "false") in ("true", "1")
        key = (target[0], target[1])
        if key in self.drivers:
            raise SspError(f"{where}: connection {self._text(connection)}: '{'.'.join(key[0])}.{key[1]}' "
                           f"is already driven ({self.drivers[key][4]})")
        self.drivers[key] = ((source[0], source[1]), factor, offset, suppress, where)

    @staticmethod
    def _text(connection: etree._Element) -> str:
        def end(e: str) -> str:
            element = connection.get(f"{e}Element")
            return (f"{element}." if element else "") + connection.get(f"{e}Connector")
        return f"{end('start')} -> {end('end')}"

    @staticmethod
    def _is_source(connector: Connector, own: bool) -> bool:
        outward = ("output", "calculatedParameter")
        inward = ("input", "parameter", "structuralParameter")
        return connector.kind in (inward if own else outward)

    # -- links -------------------------------------------------------------------------------
    def _unit_map(self, source: Connector, target: Connector, where: str) -> tuple[float, float]:
        if source.unit is None or target.unit is None or source.unit == target.unit:
            return 1.0, 0.0
        missing = [u for u in (source.unit, target.unit) if u not in self.units]
        if missing:
            raise SspError(f"{where}: unit '{missing[0]}' is not defined in the SSD's Units "
                           "(needed to convert between the connected connectors)")
        fs, os_, es = self.units[source.unit]
        ft, ot, et = self.units[target.unit]
        if es != et:
            raise SspError(f"{where}: connects '{source.unit}' to '{target.unit}': incompatible units")
        return fs / ft, (os_ - ot) / ft  # SI = f u + o

    def _connector(self, node: Node) -> Connector:
        owner, name = node
        return self.components[owner].connectors[name] if owner in self.components else self.system_connectors[node]

    def _upstream(self, node: Node):
        """The connections from ``node`` back to where its value comes from: (source, node it
        feeds, factor, offset, suppressUnitConversion, file:line), nearest first."""
        for _ in range(len(self.drivers)):  # a chain visits each connection at most once
            if node not in self.drivers:
                return
            source, factor, offset, suppress, at = self.drivers[node]
            yield source, node, factor, offset, suppress, at
            node = source

    def _links(self) -> list[Link]:
        links = []
        for owner, component in self.components.items():
            for name in component.connectors:
                factor, offset, where, origin = 1.0, 0.0, None, None
                for source, node, f, o, suppress, at in self._upstream((owner, name)):
                    where, origin = where or at, source
                    if not suppress:
                        fu, ou = self._unit_map(self._connector(source), self._connector(node), at)
                        f, o = f * fu, f * ou + o  # the transformation in addition to the unit conversion
                    factor, offset = factor * f, factor * o + offset
                if origin is not None and origin[0] in self.components:
                    links.append(Link((self.components[origin[0]], origin[1]), (component, name), factor, offset,
                                      where))
        return links

    # -- parameters --------------------------------------------------------------------------
    def _collect_bindings(self, element: etree._Element, path: tuple[str, ...], depth: int) -> None:
        for binding in element.iterfind("ssd:ParameterBindings/ssd:ParameterBinding", NS):
            self.bindings.append((depth, len(self.bindings), path, binding, self.ssd))

    def _document(self, binding: etree._Element, child: str, attribute_owner: etree._Element,
                  where: str) -> tuple[etree._Element | None, str]:
        """The document a binding names (``source``) or holds inline: ``ssd:ParameterValues``
        wraps its ``ssv:ParameterSet``; ``ssd:ParameterMapping`` holds ``ssm:ParameterMapping``
        itself (``child``)."""
        inline = binding.find(child, NS)
        if inline is not None:
            if _local(inline) == "ParameterMapping":
                return inline, self.label
            inner = next(iter(inline), None)
            if inner is None:
                return None, self.label
            return inner, self.label
        source = attribute_owner.get("source")
        if not source:
            return None, self.label
        path = self.archive.resolve(source, self.ssd, where)
        label = self.archive.label(path)
        root = parse_document(path, label)
        validate_document(root, label)
        return root, label

    def _values(self, parameter_set: etree._Element, label: str) -> dict[str, tuple[Any, str]]:
        from lxml import etree  # lazy: lxml only where an SSP is written or read
        values = {}
        for p in parameter_set.iterfind("ssv:Parameters/ssv:Parameter", NS):
            typed = next((t for t in p if etree.QName(t).namespace == NS["ssv"]), None)
            where = f"{label}:{p.sourceline}"
            kind = _local(typed) if typed is not None else "?"
            text = typed.get("value") if typed is not None else None
            if kind in _REAL:
                value: Any = _float(typed, "value", 0.0, label)
                if typed.get("unit"):
                    value = Quantity(value, typed.get("unit"))
            elif kind in _INTEGER:
                value = int(text)
            elif kind == "Boolean":
                value = text in ("true", "1")
            elif kind in ("String", "Enumeration"):
                value = text
            else:
                raise self.refuse(typed if typed is not None else p, f"parameter '{p.get('name')}' of type {kind}",
                                  label)
            values[p.get("name")] = (value, where)
        return values

    def _mapping(self, mapping: etree._Element, label: str) -> dict[str, list[tuple[str, Any]]]:
        """Each source parameter's targets (one parameter may set several, as OMSimulator maps one
        value onto inputs and parameters alike), each with its transformation."""
        entries: dict[str, list[tuple[str, Any]]] = {}
        for entry in mapping.iterfind("ssm:MappingEntry", NS):
            transform = next(iter(entry), None)
            if transform is not None and _local(transform) not in ("LinearTransformation", "Annotations"):
                raise self.refuse(transform, "only linear transformations are applied in parameter mappings", label)
            entries.setdefault(entry.get("source"), []).append((entry.get("target"), transform))
        return entries

    def _apply_bindings(self) -> None:
        # deeper levels first, so that higher levels (applied later) take precedence; in a level, document order
        for _, _, scope, binding, _ in sorted(self.bindings, key=lambda b: (-b[0], b[1])):
            where = self.at(binding)
            if binding.get("type", "application/x-ssp-parameter-set") != "application/x-ssp-parameter-set":
                raise self.refuse(binding, f"parameter binding of type '{binding.get('type')}'")
            values_root, values_label = self._document(binding, "ssd:ParameterValues", binding, where)
            if values_root is None:
                continue
            values = self._values(values_root, values_label)
            unmapped: set[str] = set()  # under a mapping: the parameters it has no entry for
            mapping_element = binding.find("ssd:ParameterMapping", NS)
            if mapping_element is not None:
                mapping_root, mapping_label = self._document(mapping_element, "ssm:ParameterMapping",
                                                             mapping_element, where)
                if mapping_root is not None and _local(mapping_root) == "ParameterMapping":
                    mapping = self._mapping(mapping_root, mapping_label)
                    mapped = {}
                    for name, (given, at) in values.items():
                        if name not in mapping:
                            unmapped.add(name)
                        for target, transform in mapping.get(name, [(name, None)]):
                            value = given
                            if transform is not None and _local(transform) == "LinearTransformation":
                                value = _transformed(value, _float(transform, "factor", 1.0, mapping_label),
                                                     _float(transform, "offset", 0.0, mapping_label))
                            mapped[target] = (value, at)
                    values = mapped
            prefix = binding.get("prefix") or ""
            for name, (value, at) in values.items():
                # under a mapping, a parameter it does not map applies by name where that names
                # something, and is left out where it does not (the mapping selects; OMSimulator's
                # SSVs carry whole product data sets of which a mapping uses a few)
                self._set(scope, prefix + name, value, at, optional=name in unmapped)

    def _set(self, scope: tuple[str, ...], name: str, value: Any, where: str, optional: bool = False) -> None:
        if scope in self.components:
            if (scope, name) not in self.through_connections:
                self._set_variable(self.components[scope], name, value, where)
            return
        dotted = ".".join(scope)
        full = f"{dotted}.{name}" if dotted else name
        owners = sorted((c for c in self.components.values() if full.startswith(c.dotted + ".")),
                        key=lambda c: len(c.dotted), reverse=True)
        if owners:
            variable = full[len(owners[0].dotted) + 1:]
            if (owners[0].path, variable) not in self.through_connections:
                self._set_variable(owners[0], variable, value, where)
            return
        systems = {".".join(p) + ("." if p else "") + n: (p, n) for (p, n) in self.system_connectors}
        if full in systems:
            self.bound[systems[full]] = (value, where)
            targets = [(owner, conn) for owner, c in self.components.items() for conn in c.connectors
                       if self._feeds(systems[full], (owner, conn))]
            for owner, conn in targets:
                self._set_variable(self.components[owner], conn, self._carried(systems[full], (owner, conn), value),
                                   where)
                self.through_connections.add((owner, conn))
            return
        if optional:
            return
        raise SspError(f"{where}: parameter '{name}' names no component variable or system connector "
                       f"(in '{dotted or 'the top system'}')")

    def _carried(self, source: Node, node: Node, value: Any) -> Any:
        """``value`` at ``source`` as it reaches ``node``: each connection's linear transformation
        on the way applied, the one nearest the source first (target = factor source + offset)."""
        if source == node:
            return value
        chain = []
        for upstream, _fed, factor, offset, *_ in self._upstream(node):
            chain.append((factor, offset))
            if upstream == source:
                break
        if isinstance(value, bool) or not isinstance(value, (int, float, Quantity)):
            return value  # (booleans and strings pass connections unchanged)
        for factor, offset in reversed(chain):
            value = _transformed(value, factor, offset)
        return value

    def _feeds(self, source: Node, node: Node) -> bool:
        return any(upstream == source for upstream, *_ in self._upstream(node))

    @staticmethod
    def _set_variable(component: Component, name: str, value: Any, where: str) -> None:
        component.start_values[name] = value
        component.value_origin[name] = where

    # -- experiment --------------------------------------------------------------------------
    def _experiment(self, root: etree._Element, system: etree._Element) -> tuple[float, float | None, float | None]:
        experiment = root.find("ssd:DefaultExperiment", NS)
        start = _float(experiment, "startTime", 0.0, self.label) if experiment is not None else 0.0
        stop = _float(experiment, "stopTime", float("nan"), self.label) if experiment is not None else float("nan")
        step = None
        places = [e for e in (experiment, system.find("ssd:Annotations", NS)) if e is not None]
        for place in places:
            for element in place.iter():
                for attribute in ("baseStepSize", "stepSize", "fixedStepSize", "step"):
                    if element.get(attribute) is not None and step is None:
                        step = _float(element, attribute, 0.0, self.label)
        return start, (None if stop != stop else stop), step


def read_system(archive: SspArchive, ssd: str = DEFAULT_SSD) -> SystemStructure:
    """The flattened system of ``ssd`` in ``archive`` (validated against the SSP schemas)."""
    if not re.fullmatch(r"[\w.-]+\.ssd", ssd):
        raise SspError(f"{archive.path}: '{ssd}' is not the name of an .ssd file at the archive's root")
    path = archive.root / ssd
    if not path.is_file():
        raise SspError(f"{archive.path}: no {ssd} in the archive")
    return _Reader(archive, path).read()
