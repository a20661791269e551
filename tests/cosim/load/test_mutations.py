"""Property: whatever is done to a valid diagram, loading it raises nothing but DiagramError."""

from __future__ import annotations

import copy
import os

import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import cosim
from cosim.load.yaml_source import read_yaml
from tests.conftest import DIAGRAMS

# CI runs a fixed sequence (reproducible); COSIM_FUZZ=N explores N fresh random examples per test.
MAX = int(os.environ.get("COSIM_FUZZ", "300"))
FIXED = "COSIM_FUZZ" not in os.environ

BASES = [read_yaml((DIAGRAMS / name).read_text(), name)[0]
         for name in ("spring_mass_integrators.yaml", "sampled_pi_motor.yaml", "spring_mass.yaml")]

scalars = st.one_of(
    st.none(), st.booleans(), st.integers(-10**6, 10**6), st.floats(allow_nan=True, allow_infinity=True),
    st.text(max_size=12), st.sampled_from(["${k}", "-${k}", "${nope}", "a.y", "force.y", "plant.u[3]", "rk4",
                                           "continuous", "constant", "Gain", "x:y", "os:system", "0.01", "fmu"]),
)
values = st.recursive(scalars, lambda inner: st.one_of(st.lists(inner, max_size=4),
                                                       st.dictionaries(st.text(max_size=6), inner, max_size=3)),
                      max_leaves=8)


def _paths(node, prefix=()):
    yield prefix
    if isinstance(node, dict):
        for k, v in node.items():
            yield from _paths(v, (*prefix, k))
    elif isinstance(node, list):
        for i, v in enumerate(node):
            yield from _paths(v, (*prefix, i))


@st.composite
def mutated(draw):
    doc = copy.deepcopy(draw(st.sampled_from(BASES)))
    for _ in range(draw(st.integers(1, 3))):
        paths = [p for p in _paths(doc) if p]
        if not paths:
            break
        path = draw(st.sampled_from(paths))
        parent = doc
        for part in path[:-1]:
            parent = parent[part]
        action = draw(st.sampled_from(["replace", "delete", "rename", "duplicate"]))
        if action == "replace":
            parent[path[-1]] = draw(values)
        elif action == "delete":
            del parent[path[-1]]
        elif action == "rename" and isinstance(parent, dict):
            parent[draw(st.text(max_size=8))] = parent.pop(path[-1])
        elif action == "duplicate" and isinstance(parent, list):
            parent.append(copy.deepcopy(parent[path[-1]]))
    return doc


def _load_and_run(text: str) -> None:
    try:
        diagram = cosim.load_text(text, "mutant.yaml")
    except cosim.DiagramError:
        return
    diagram.simulate(t_end=10 * diagram.simulation.step)


@settings(max_examples=MAX, deadline=None, suppress_health_check=[HealthCheck.too_slow], derandomize=FIXED)
@given(mutated())
def test_structural_mutations_raise_only_diagram_errors(doc):
    _load_and_run(yaml.safe_dump(doc, sort_keys=False))


@settings(max_examples=MAX, deadline=None, derandomize=FIXED)
@given(st.data())
def test_textual_mutations_raise_only_diagram_errors(data):
    text = (DIAGRAMS / "spring_mass.yaml").read_text()
    for _ in range(data.draw(st.integers(1, 4))):
        i = data.draw(st.integers(0, len(text)))
        j = data.draw(st.integers(i, min(len(text), i + 6)))
        text = text[:i] + data.draw(st.sampled_from(["", "[", "]", "{", "}", ":", "-", "\n", "  ", "${", "x",
                                                    "0", "&a", "*a", "!!python/object:os.system", "<<: *a"])) + text[j:]
    _load_and_run(text)
