"""Diagrams are standard YAML 1.2: every shipped file reads to the same data with PyYAML and
ruamel.yaml and validates against `cosim schema` (or `cosim schema --sweep`); the old private
spelling gets an error that shows the standard one, and `cosim format` upgrades a file."""

from __future__ import annotations

import json
import shutil

import jsonschema
import numpy as np
import pytest
import yaml
from ruamel.yaml import YAML

import cosim
from blocks.library import available_blocks
from cosim.cli import main
from cosim.load.format import format_text
from cosim.load.schema import diagram_schema
from cosim.load.spelling import quote_old_spellings
from cosim.sweeps.spec import sweep_schema
from tests.conftest import DIAGRAMS

SHIPPED = sorted(DIAGRAMS.glob("*.yaml"))

#: the earlier private spelling of the shipped diagrams, as they stood before standard YAML
OLD_SPRING_MASS = (DIAGRAMS / "spring_mass.yaml").read_text().replace('"-${k}"', "-${k}").replace(
    '["plant.y[0]", scale.u]', "[plant.y[0], scale.u]")


def ruamel_safe(text: str):
    return YAML(typ="safe", pure=True).load(text)  # YAML 1.2


@pytest.mark.parametrize("path", SHIPPED, ids=lambda p: p.name)
def test_pyyaml_and_ruamel_read_every_shipped_file_to_the_same_data(path):
    text = path.read_text()
    assert yaml.safe_load(text) == ruamel_safe(text)


@pytest.mark.parametrize("path", SHIPPED, ids=lambda p: p.name)
def test_every_shipped_file_validates_against_its_schema_with_jsonschema(path):
    data = yaml.safe_load(path.read_text())
    schema = sweep_schema() if "sweep" in data else diagram_schema(available_blocks())
    jsonschema.Draft202012Validator(schema).validate(data)


def test_every_shipped_file_is_canonical(capsys):
    assert main(["format", "--check", *map(str, SHIPPED)]) == 0
    assert f"0 of {len(SHIPPED)} files would be reformatted" in capsys.readouterr().err


def test_the_sweep_schema_is_printed_and_rejects_what_an_editor_should_flag(capsys):
    assert main(["schema", "--sweep"]) == 0
    schema = json.loads(capsys.readouterr().out)
    jsonschema.Draft202012Validator.check_schema(schema)
    validator = jsonschema.Draft202012Validator(schema)
    good = {"sweep": {"diagram": "d.yaml", "grid": {"a.b": [1, 2]}}, "metrics": {"m": {"rms": "a.y[0]"}}}
    assert validator.is_valid(good)
    for bad in ({"sweep": {"grid": {}}}, {"sweep": {"diagram": "d.yaml", "grids": {}}},
                {"sweep": {"diagram": "d.yaml", "random": {"a.b": "gauss(0, 1)"}}},
                {"sweep": {"diagram": "d.yaml"}, "metrics": {"m": {"rms": "a.y", "max_abs": "a.y"}}}):
        assert not validator.is_valid(bad), bad


def test_the_old_spelling_gets_the_standard_one_at_its_position(tmp_path):
    path = tmp_path / "old.yaml"
    path.write_text(OLD_SPRING_MASS)
    with pytest.raises(cosim.DiagramError) as caught:
        cosim.load(path)
    error = caught.value
    line = OLD_SPRING_MASS.splitlines().index("    params: {A: [[0, 1], [-${k}, -0.4]], B: [[0], [1]], C: [[1, 0]], "
                                              "D: [[0]], x0: [0.1, 0]}") + 1
    assert error.where == f"{path}:{line}:27"
    assert error.message.startswith("-${k} inside [...] or {...} is not standard YAML")
    assert error.hint.startswith('write it as: params: {A: [[0, 1], ["-${k}", -0.4]]')


@pytest.mark.parametrize(("old", "standard"), [
    ("  - [plant.y[0], scale.u]", '- ["plant.y[0]", scale.u]'),
    ("  panels: [{y: [arm.c[1]]}]", 'panels: [{y: ["arm.c[1]"]}]'),
    ("  metric: {rms: controller.e[0], window: [5, 17]}", 'metric: {rms: "controller.e[0]", window: [5, 17]}'),
])
def test_each_old_spelling_names_its_standard_spelling(old, standard):
    with pytest.raises(cosim.DiagramError, match=r"write it as: " + __import__("re").escape(standard)):
        cosim.load_text(f"diagram: d\nblocks:\n  g: {{type: Gain}}\nx:\n{old}\n")


def test_block_context_needs_no_quotes_and_a_connection_may_be_a_from_to_mapping():
    text = ("diagram: d\nparameters: {k: 2.0}\nblocks:\n  s: {type: Sine}\n  m: {type: Mux, params: {sizes: [1, 1]}}\n"
            "  g:\n    type: Gain\n    params:\n      k: -${k}\nconnections:\n  - {from: s.y, to: 'm.u1'}\n"
            "  - - s.y\n    - m.u2\n  - - m.y[1]\n    - g.u\n")
    assert yaml.safe_load(text) == ruamel_safe(text)
    diagram = cosim.load_text(text)
    assert [str(c.source) for c in diagram.connections] == ["s.y", "s.y", "m.y[1]"]
    assert diagram.blocks["g"].params.k == -2.0


def test_format_upgrades_an_old_file_keeping_comments_and_order_and_the_results(tmp_path, capsys):
    old = tmp_path / "spring_mass.yaml"
    old.write_text(OLD_SPRING_MASS.replace("plant:", "plant:   # the mass", 1))
    assert main(["format", "--check", str(old)]) == 1
    assert "would reformat" in capsys.readouterr().err
    assert main(["format", "--in-place", str(old)]) == 0
    upgraded = old.read_text()
    assert yaml.safe_load(upgraded) == ruamel_safe(upgraded)
    assert "plant:   # the mass" in upgraded and upgraded.index("blocks:") < upgraded.index("connections:")
    assert upgraded == (DIAGRAMS / "spring_mass.yaml").read_text().replace("plant:", "plant:   # the mass", 1)
    assert np.array_equal(cosim.load(old).simulate().data, cosim.load(DIAGRAMS / "spring_mass.yaml").simulate().data)
    assert main(["format", "--check", str(old)]) == 0


def test_format_quotes_what_yaml_1_1_readers_read_otherwise():
    text = "a: 1e-3\noff: 2\nlist: [on, 'no', 0:10]\n"
    formatted = format_text(text)
    assert formatted == 'a: 0.001\n"off": 2\nlist: ["on", \'no\', "0:10"]\n'
    assert yaml.safe_load(formatted) == ruamel_safe(formatted) == {"a": 0.001, "off": 2, "list": ["on", "no", "0:10"]}


def test_quoting_leaves_quoted_text_comments_and_block_scalars_alone():
    text = ("d: >\n  text with [a.b[0]] and paper's ${x}\n"
            "e: ['a.b[0]', \"${y}\"]  # [c.d[1]]\nf: [a.b[2], -${z}]\n")
    assert quote_old_spellings(text) == text.replace("[a.b[2], -${z}]", '["a.b[2]", "-${z}"]')


def test_a_folder_of_old_diagrams_is_upgraded_in_one_command(tmp_path):
    for path in SHIPPED:
        shutil.copy(path, tmp_path / path.name)
    (tmp_path / "spring_mass.yaml").write_text(OLD_SPRING_MASS)
    assert main(["format", "--in-place", *map(str, sorted(tmp_path.glob("*.yaml")))]) == 0
    for path in SHIPPED:
        assert (tmp_path / path.name).read_text() == path.read_text()


def test_format_names_the_file_and_position_of_bad_yaml_and_a_missing_file(tmp_path, capsys):
    bad = tmp_path / "bad.yaml"
    bad.write_text("diagram: d\nblocks: {a: [1, 2}\n")
    assert main(["format", "--check", str(bad)]) == 2
    assert f"{bad}:2:" in capsys.readouterr().err
    assert main(["format", str(tmp_path / "missing.yaml")]) == 2
    assert "missing.yaml: error: cannot read" in capsys.readouterr().err
    assert main(["format", str(bad), str(bad)]) == 2  # several files: --check or --in-place
