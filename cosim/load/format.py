"""``cosim format``: a diagram (or sweep file) as canonical standard YAML, comments and key order
kept (ruamel.yaml's round trip), so that every YAML 1.1 or 1.2 reader reads the same data.

What it changes: old-spelling items in flow collections are quoted (``cosim.load.spelling``);
numbers in exponent form without a dot (``1e-3``, a string to YAML 1.1 readers such as PyYAML)
get one; words YAML 1.1 reads as booleans (``on``, ``no``, ...) and ranges it reads as base-60
numbers (``0:10``) are quoted. Everything else,
comments, blank lines, flow or block style, quoting, stays as written. Lines are not re-wrapped.
"""

from __future__ import annotations

import io
import re
from pathlib import Path
from typing import TYPE_CHECKING

from cosim.errors import DiagramError
from cosim.load.spelling import quote_old_spellings

if TYPE_CHECKING:  # annotations only
    from ruamel.yaml import YAML

__all__ = ["format_file", "format_text"]

#: what PyYAML (YAML 1.1) reads as a boolean and YAML 1.2 as a string (it leaves out y and n)
_YAML11_BOOLEANS = {"yes", "no", "on", "off"}
#: what PyYAML reads as a base-60 number (``0:10`` is 10 to it): a grid range start:stop is a string
_SEXAGESIMAL = re.compile(r"^[-+]?[0-9][0-9_]*(?::[0-5]?[0-9])+(?:\.[0-9_]*)?$")  # PyYAML's, with their capitalisations


def _round_trip() -> YAML:
    from ruamel.yaml import YAML  # lazy: ruamel.yaml (0.1 s) only where a diagram is formatted
    yaml = YAML(typ="rt")  # YAML 1.2, comments and order kept, safe: no Python tags
    yaml.preserve_quotes = True
    yaml.width = 4096  # never re-wrap a line
    yaml.indent(mapping=2, sequence=4, offset=2)
    return yaml


def _portable(value):
    """``value`` with the scalars YAML 1.1 and 1.2 readers read differently made unambiguous."""
    from ruamel.yaml.comments import (  # lazy: ruamel.yaml (0.1 s) only where a diagram is formatted
        CommentedMap,
        CommentedSeq,
    )
    from ruamel.yaml.scalarfloat import ScalarFloat  # lazy: ruamel.yaml (0.1 s) only where a diagram is formatted
    from ruamel.yaml.scalarstring import DoubleQuotedScalarString  # lazy: as the line above
    if isinstance(value, CommentedMap):
        for key in list(value):
            item = _portable(value[key])
            if isinstance(key, str) and key.lower() in _YAML11_BOOLEANS:
                position = list(value).index(key)
                del value[key]
                value.insert(position, DoubleQuotedScalarString(key), item)
            else:
                value[key] = item
        return value
    if isinstance(value, CommentedSeq):
        for i, item in enumerate(value):
            value[i] = _portable(item)
        return value
    if isinstance(value, ScalarFloat) and value._prec < 0:  # 1e-3: no dot, a string to YAML 1.1
        return float(value)
    if type(value) is str and (value.lower() in _YAML11_BOOLEANS or _SEXAGESIMAL.match(value)):  # plain, unquoted
        return DoubleQuotedScalarString(value)
    return value


def format_text(text: str, source: str = "<string>") -> str:
    """The canonical standard spelling of the YAML ``text`` (a diagram or a sweep file)."""
    from ruamel.yaml.error import (  # lazy: ruamel.yaml (0.1 s) only where a diagram is formatted
        MarkedYAMLError,
        YAMLError,
    )
    yaml = _round_trip()
    try:
        data = yaml.load(quote_old_spellings(text))
    except MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        where = f"{source}:{mark.line + 1}:{mark.column + 1}" if mark else source
        raise DiagramError(where, f"invalid YAML: {exc.problem or exc.context}") from None
    except YAMLError as exc:
        raise DiagramError(source, f"invalid YAML: {exc}") from None
    out = io.StringIO()
    yaml.dump(_portable(data), out)
    return out.getvalue()


def format_file(path: str | Path, in_place: bool = False) -> tuple[bool, str]:
    """(whether the file is not yet canonical, its canonical text); ``in_place`` writes it."""
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as exc:
        raise DiagramError(str(path), f"cannot read: {exc.strerror}") from None
    formatted = format_text(text, str(path))
    if in_place and formatted != text:
        path.write_text(formatted)
    return formatted != text, formatted
