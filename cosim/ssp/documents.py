"""SSP documents (``.ssd``, ``.ssv``, ``.ssm``) read with lxml and checked against the SSP
standard's XML schemas (``schemas/1.0`` from SSP 1.0.1, ``schemas/2.0`` from SSP 2.0; BSD 2-Clause,
Modelica Association Project "SSP", see ``schemas/LICENSE.txt``). Errors name the file and line."""

from __future__ import annotations

from functools import cache
from pathlib import Path
from typing import TYPE_CHECKING

from cosim.ssp.archive import SspError

if TYPE_CHECKING:  # annotations only
    from lxml import etree

__all__ = ["NS", "parse_document", "schema_errors", "validate_document"]

_SCHEMAS = Path(__file__).resolve().parent / "schemas"

NS = {
    "ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
    "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
    "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues",
    "ssm": "http://ssp-standard.org/SSP1/SystemStructureParameterMapping",
    "ssb": "http://ssp-standard.org/SSP1/SystemStructureSignalDictionary",
}

_ROOTS = {  # root element -> schema file
    f"{{{NS['ssd']}}}SystemStructureDescription": "SystemStructureDescription.xsd",
    f"{{{NS['ssv']}}}ParameterSet": "SystemStructureParameterValues.xsd",
    f"{{{NS['ssm']}}}ParameterMapping": "SystemStructureParameterMapping.xsd",
    f"{{{NS['ssb']}}}SignalDictionary": "SystemStructureSignalDictionary.xsd",
}


@cache
def _schema(version: str, filename: str) -> etree.XMLSchema:
    from lxml import etree  # lazy: lxml only where an SSP is written or read
    return etree.XMLSchema(etree.parse(str(_SCHEMAS / version / filename)))


def _parser() -> etree.XMLParser:
    # no DTDs, no entities, no network: a document cannot make us read anything else
    from lxml import etree  # lazy: lxml only where an SSP is written or read
    return etree.XMLParser(resolve_entities=False, no_network=True, load_dtd=False, huge_tree=False,
                           remove_comments=True)


def parse_document(path: Path, label: str) -> etree._Element:
    """The root element of the XML file ``path`` (``label`` names it in errors)."""
    from lxml import etree  # lazy: lxml only where an SSP is written or read
    try:
        return etree.parse(str(path), _parser()).getroot()
    except etree.XMLSyntaxError as exc:
        line, column = exc.position if exc.position else (0, 0)
        raise SspError(f"{label}:{line}:{column}: malformed XML: {exc.msg}") from None
    except OSError as exc:
        raise SspError(f"{label}: cannot read: {exc}") from None


def _version(root: etree._Element) -> str:
    version = root.get("version", "")
    return "1.0" if version.startswith("1.") else "2.0"


def schema_errors(root: etree._Element, label: str) -> list[str]:
    """What the SSP schema for ``root``'s kind and version says is wrong, as ``file:line: text``."""
    from lxml import etree  # lazy: lxml only where an SSP is written or read
    schema_file = _ROOTS.get(root.tag)
    if schema_file is None:
        return [f"{label}:{root.sourceline}: root element {etree.QName(root).localname} "
                f"(namespace {etree.QName(root).namespace}) is not an SSP document"]
    schema = _schema(_version(root), schema_file)
    if schema.validate(root.getroottree()):
        return []
    return [f"{label}:{e.line}: {e.message}" for e in schema.error_log]


def validate_document(root: etree._Element, label: str) -> None:
    """Raise SspError with the schema's first complaints (at most three) if ``root`` is invalid."""
    errors = schema_errors(root, label)
    if errors:
        more = f"\n  ... and {len(errors) - 3} more" if len(errors) > 3 else ""
        raise SspError("not valid against the SSP schema:\n  " + "\n  ".join(errors[:3]) + more)
