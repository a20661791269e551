"""The quick schema check (``cosim.load.conforms``, issue #29) says "conforms" only where
jsonschema finds no error, and "does not" only where it finds one: on every YAML document of the
repository and on thousands of mutations of the valid diagrams (a key dropped, added, misspelt, a
value of another type or out of range)."""

from __future__ import annotations

import copy
import random
from pathlib import Path

import jsonschema
import pytest

from cosim.errors import DiagramError
from cosim.load.conforms import conforms
from cosim.load.schema import diagram_schema
from cosim.load.yaml_source import read_yaml

ROOT = Path(__file__).resolve().parents[3]
DOCUMENTS = sorted(p for p in ROOT.rglob("*.yaml") if ".git" not in p.parts)
SCHEMA = diagram_schema()
VALIDATOR = jsonschema.Draft202012Validator(SCHEMA)


def _read(path: Path):
    try:
        return read_yaml(path.read_text(encoding="utf-8"), str(path))[0]
    except (DiagramError, UnicodeDecodeError):
        return None


def _agrees(document) -> bool | None:
    quick = conforms(document, SCHEMA)
    valid = VALIDATOR.is_valid(document)
    assert quick is None or quick == valid, (quick, valid)
    return quick


@pytest.mark.parametrize("path", DOCUMENTS, ids=lambda p: str(p.relative_to(ROOT)))
def test_it_agrees_with_jsonschema_on_every_document(path):
    document = _read(path)
    if document is not None:
        _agrees(document)


def test_the_paper_conforms_without_jsonschema():
    assert conforms(_read(ROOT / "diagrams" / "gierlak2019.yaml"), SCHEMA) is True


VALUES = [None, True, False, 0, 1, -1, 2.5, -0.001, 1e-3, 0.0, "", "x", "plant.y", "plant.y[0]", "${k}", "rk4",
          "continuous", [], [1], ["a.b", "c.d"], [["a.b", "c.d"]], {}, {"x": 1}, {"from": "a.b", "to": "c.d"}]


def _paths(node, path=()):
    yield path
    if isinstance(node, dict):
        for key, value in node.items():
            yield from _paths(value, (*path, key))
    elif isinstance(node, list):
        for index, value in enumerate(node):
            yield from _paths(value, (*path, index))


def _mutated(document, rng: random.Random):
    mutant = copy.deepcopy(document)
    path = rng.choice(list(_paths(mutant)))
    if not path:
        return mutant
    parent = mutant
    for part in path[:-1]:
        parent = parent[part]
    last = path[-1]
    action = rng.randrange(4)
    if action == 0:
        del parent[last]
    elif action == 1 and isinstance(parent, dict):
        parent[str(last) + rng.choice(["x", "_", "s"])] = parent.pop(last)
    elif action == 2 and isinstance(parent, dict):
        parent[rng.choice(["extra", "type", "params", "sample_time", "t_end", "1bad", "simulation"])] = \
            rng.choice(VALUES)
    else:
        parent[last] = copy.deepcopy(rng.choice(VALUES))
    return mutant


def test_it_agrees_with_jsonschema_on_mutated_diagrams():
    rng = random.Random(29)
    valid = [d for d in map(_read, sorted((ROOT / "diagrams").glob("*.yaml"))) if d and VALIDATOR.is_valid(d)]
    assert valid
    told = 0
    for document in valid:
        for _ in range(400):
            mutant = _mutated(document, rng)
            for _ in range(rng.randrange(3)):
                mutant = _mutated(mutant, rng)
            told += _agrees(mutant) is not None
    assert told > 0.9 * 400 * len(valid)  # it can tell nearly always (else it would save nothing)
