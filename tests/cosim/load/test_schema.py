"""`cosim schema`: a JSON Schema that validates every shipped diagram and rejects broken ones."""

from __future__ import annotations

import json

import jsonschema
import pytest
import yaml

from cosim.cli import main
from tests.conftest import DIAGRAMS


@pytest.fixture(scope="module")
def schema():
    from blocks.library import available_blocks
    from cosim.load.schema import diagram_schema

    return diagram_schema(available_blocks())


def _read(path):
    from cosim.load.yaml_source import read_yaml

    return read_yaml(path.read_text(), str(path))[0]


def test_cosim_schema_prints_a_valid_draft_2020_12_schema(capsys):
    assert main(["schema"]) == 0
    printed = json.loads(capsys.readouterr().out)
    jsonschema.Draft202012Validator.check_schema(printed)
    assert "Gain" in json.dumps(printed)


@pytest.mark.parametrize("path", [p for p in sorted(DIAGRAMS.glob("*.yaml")) if "sweep" not in _read(p)],
                         ids=lambda p: p.name)
def test_every_shipped_diagram_validates(schema, path):  # (sweep files are not diagrams)
    jsonschema.validate(_read(path), schema)


@pytest.mark.parametrize("text", [
    "diagram: d\nblocks: {g: {type: Gain, params: {kk: 1}}}",
    "diagram: d\nblocks: {g: {type: Gain, params: {k: fast}}}",
    "diagram: d\nblocks: {w: {type: Sine, params: {frequency_hz: -1}}}",
    "diagram: d\nblocks: {g: {type: Gain}}\nsimulation: {solver: rk5}",
    "diagram: d\nblocks: {g: {type: Gain}}\nconnections: [[g.y]]",
])
def test_the_detailed_schema_rejects_what_an_editor_should_flag(schema, text):
    with pytest.raises(jsonschema.ValidationError):
        jsonschema.validate(yaml.safe_load(text), schema)


def test_references_are_accepted_where_numbers_are(schema):
    text = 'diagram: d\nparameters: {k: 2}\nblocks: {g: {type: Gain, params: {k: "${k}"}}}'
    jsonschema.validate(yaml.safe_load(text), schema)
