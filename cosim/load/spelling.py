"""The standard YAML spelling of element endpoints and ``${name}`` references.

Inside a flow collection (``[...]``, ``{...}``) standard YAML reads ``[`` and ``{`` as the start
of a list or mapping, so ``[plant.y[0], scale.u]`` and ``[-${k}, 0]`` are not YAML: the items
must be quoted there (``["plant.y[0]", scale.u]``, ``["-${k}", 0]``). In block context
(``- plant.y[0]``, ``k: ${k}``) the plain spelling is already standard. Diagrams written for the
loader's earlier, private spelling are upgraded by ``quote_old_spellings`` (what ``cosim format``
does); the loader itself never rewrites text, it only uses this to say how to write an item.
"""

from __future__ import annotations

import re

__all__ = ["first_old_spelling", "quote_old_spellings"]

#: an element endpoint (``block.port[i]``) or a reference (``${name}``, ``-${name}``), plain
_OLD = re.compile(r"-?\$\{[A-Za-z_]\w*\}|[A-Za-z_]\w*\.[A-Za-z_]\w*\[\d+\]")


_BLOCK_SCALAR = re.compile(r"(?:^|[\s:-])[|>][-+0-9]*\s*(?:#.*)?$")


def _starts_scalar(before: str) -> bool:
    """Whether a quote after ``before`` (the line so far) opens a quoted scalar, as YAML reads
    it: at the start of a node, not inside a plain scalar such as ``paper's``."""
    stripped = before.rstrip()
    if not stripped or stripped[-1] in "[{,":
        return True
    return stripped[-1] in ":-?" and len(stripped) < len(before)


def _quoted_spans(text: str):
    """Yield (start, end) of the old spellings standing in flow context in ``text``."""
    depth, offset, block_indent = 0, 0, None
    for line in text.split("\n"):
        start, indent = offset, len(line) - len(line.lstrip(" "))
        offset += len(line) + 1
        if block_indent is not None:  # the content of a block scalar (| or >): literal text
            if not line.strip() or indent > block_indent:
                continue
            block_indent = None
        i, n = 0, len(line)
        while i < n:
            char = line[i]
            if char == "#" and (i == 0 or line[i - 1] in " \t"):
                break
            if char in "'\"" and _starts_scalar(line[:i]):
                end = i + 1
                while end < n and line[end] != char:
                    end += 2 if char == '"' and line[end] == "\\" else 1
                i = end + 1
                continue
            match = _OLD.match(line, i) if depth else None
            if match and (i == 0 or not (line[i - 1].isalnum() or line[i - 1] in "_.$")):
                yield start + match.start(), start + match.end()
                i = match.end()
                continue
            if char in "[{":
                depth += 1
            elif char in "]}" and depth:
                depth -= 1
            i += 1
        if not depth and _BLOCK_SCALAR.search(line.split(" #")[0] if " #" in line else line):
            block_indent = indent


def quote_old_spellings(text: str) -> str:
    """``text`` with every old-spelling item in flow context double-quoted (nothing else changes)."""
    out, last = [], 0
    for start, end in _quoted_spans(text):
        out += [text[last:start], '"', text[start:end], '"']
        last = end
    return "".join(out) + text[last:]


def first_old_spelling(text: str) -> tuple[int, int, str, str] | None:
    """The first old-spelling item: (line, column, item, its line written the standard way),
    0-based; None where there is none."""
    for start, end in _quoted_spans(text):
        line = text.count("\n", 0, start)
        column = start - (text.rfind("\n", 0, start) + 1)
        return line, column, text[start:end], quote_old_spellings(text).split("\n")[line].strip()
    return None
