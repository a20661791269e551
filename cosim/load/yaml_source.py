"""YAML reading that keeps positions: plain data plus the line and column of every value.

Standard YAML 1.2, parsed as written (no text is rewritten before the parser): inside a flow
collection an element endpoint or a reference is quoted (``["plant.y[0]", scale.u]``,
``["-${k}", 0]``); a file in the loader's earlier, private spelling gets an error at the item
that shows its standard spelling (``cosim.load.spelling``; ``cosim format`` rewrites the file).

Only PyYAML's safe node composition and scalar resolution are used (``yaml.safe_load`` level):
no tags that construct Python objects. Duplicate keys are rejected, which PyYAML itself allows.
"""

from __future__ import annotations

import functools
import re
from dataclasses import dataclass, field
from typing import Any

from cosim.errors import DiagramError
from cosim.load.spelling import first_old_spelling

__all__ = ["Locations", "read_yaml"]

Path = tuple[Any, ...]


@dataclass
class Locations:
    """Where each value (and each mapping key) of a document stands."""

    source: str
    values: dict[Path, tuple[int, int]]
    keys: dict[Path, tuple[int, int]]
    overridden: dict[Path, str] = field(default_factory=dict)

    def where(self, path: Path, key: bool = False) -> str:
        """``file:line:column`` (1-based) of the value at ``path`` (or of its key), else of the
        nearest enclosing value; the ``--set`` argument for a value set from the command line."""
        path = tuple(path)
        for n in range(len(path), 0, -1):
            if path[:n] in self.overridden:
                return self.overridden[path[:n]]
        table = self.keys if key and path in self.keys else self.values
        while path and path not in table:
            path = path[:-1]
            table = self.values
        line, column = table.get(path, (0, 0))
        return f"{self.source}:{line + 1}:{column + 1}"

    def override(self, path: Path, argument: str) -> None:
        """Record that ``path`` (and all below it) now comes from the command line."""
        self.overridden[tuple(path)] = argument


@functools.cache
def _loader_class() -> type:
    import yaml  # lazy: PyYAML (15 ms) only where a document is read, not at every start (cosim --help)

    class _Loader(yaml.SafeLoader):
        """SafeLoader reading floats and booleans as YAML 1.2 does: ``1e-3`` is a number (YAML 1.1,
        and so plain PyYAML, reads it as a string, a trap for every ``step: 1e-3``), and only
        true/false are booleans (YAML 1.1 also turns ``on``, ``off``, ``yes``, ``no`` into booleans,
        a trap for a block named ``on``)."""

    _Loader.yaml_implicit_resolvers = {k: list(v) for k, v in yaml.SafeLoader.yaml_implicit_resolvers.items()}
    for first in list(_Loader.yaml_implicit_resolvers):
        _Loader.yaml_implicit_resolvers[first] = [
            (tag, regexp) for tag, regexp in _Loader.yaml_implicit_resolvers[first]
            if tag not in ("tag:yaml.org,2002:float", "tag:yaml.org,2002:bool")
        ]
    _Loader.add_implicit_resolver(
        "tag:yaml.org,2002:bool", re.compile(r"^(?:true|True|TRUE|false|False|FALSE)$"), list("tTfF")
    )
    _Loader.add_implicit_resolver(
        "tag:yaml.org,2002:float",
        re.compile(r"""^(?:[-+]?(?:[0-9][0-9_]*)\.[0-9_]*(?:[eE][-+]?[0-9]+)?
                       |[-+]?(?:[0-9][0-9_]*)(?:[eE][-+]?[0-9]+)
                       |\.[0-9_]+(?:[eE][-+]?[0-9]+)?
                       |[-+]?\.(?:inf|Inf|INF)
                       |\.(?:nan|NaN|NAN))$""", re.X),
        list("-+0123456789."),
    )
    return _Loader


def read_yaml(text: str, source: str) -> tuple[Any, Locations]:
    """Parse ``text``; return the data and the positions. Raise DiagramError on bad YAML."""
    import yaml  # lazy: as in _loader_class

    loader = _loader_class()(text)
    try:
        node = loader.get_single_node()
        values: dict[Path, tuple[int, int]] = {}
        keys: dict[Path, tuple[int, int]] = {}
        data = _convert(loader, node, (), values, keys, source) if node is not None else None
    except yaml.MarkedYAMLError as exc:
        old = first_old_spelling(text)
        if old is not None:
            line, column, item, standard = old
            raise DiagramError(f"{source}:{line + 1}:{column + 1}",
                               f"{item} inside [...] or {{...}} is not standard YAML ('[' and '{{' start a list "
                               "or a mapping there): quote it",
                               f"write it as: {standard}   (cosim format FILE --in-place rewrites a file)") from None
        mark = exc.problem_mark or exc.context_mark
        where = f"{source}:{mark.line + 1}:{mark.column + 1}" if mark else source
        if "'\\t'" in str(exc.problem):  # YAML allows no tab in indentation, nor before a token
            raise DiagramError(where, "a tab character where YAML allows only spaces (indentation, between items)",
                               "replace the tab by spaces") from None
        raise DiagramError(where, f"invalid YAML: {exc.problem or exc.context}") from None
    except yaml.YAMLError as exc:
        raise DiagramError(source, f"invalid YAML: {exc}") from None
    finally:
        loader.dispose()
    return data, Locations(source, values, keys)


def _convert(loader, node, path, values, keys, source) -> Any:
    import yaml  # lazy: as in _loader_class
    values[path] = (node.start_mark.line, node.start_mark.column)
    if isinstance(node, yaml.MappingNode):
        loader.flatten_mapping(node)  # resolves YAML merge keys (<<) the safe way
        result: dict[Any, Any] = {}
        for key_node, value_node in node.value:
            key = loader.construct_object(key_node, deep=True)
            where = f"{source}:{key_node.start_mark.line + 1}:{key_node.start_mark.column + 1}"
            if not isinstance(key, str):
                raise DiagramError(where, f"expected a name as mapping key, got {key!r}")
            if key in result:
                raise DiagramError(where, f"duplicate key '{key}'")
            keys[(*path, key)] = (key_node.start_mark.line, key_node.start_mark.column)
            result[key] = _convert(loader, value_node, (*path, key), values, keys, source)
        return result
    if isinstance(node, yaml.SequenceNode):
        return [_convert(loader, item, (*path, i), values, keys, source) for i, item in enumerate(node.value)]
    return loader.construct_object(node, deep=True)
