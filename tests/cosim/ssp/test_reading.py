"""Reading SSPs: what the SSD says (transformations, units, nested systems, parameter sets and
mappings) reaches the FMUs, and bad SSPs are refused naming the file and the element."""

from __future__ import annotations

import shutil
import zipfile
from pathlib import Path

import numpy as np
import pytest
from lxml import etree

import cosim
from cosim.cli import main
from cosim.ssp.archive import SspError
from cosim.ssp.exporting import export_ssp
from cosim.ssp.importing import import_ssp
from fmu.importing.archive import ExtractedFmu

TINY = """
diagram: tiny
blocks:
  source: {type: Sine, params: {amplitude: 2.0, frequency_hz: 1.0}}
  gain: {type: Gain, params: {k: 3.0}}
connections: [[source.y, gain.u]]
simulation: {t_end: 0.5, step: 0.01}
"""
SSD = "{http://ssp-standard.org/SSP1/SystemStructureDescription}"
SSC = "{http://ssp-standard.org/SSP1/SystemStructureCommon}"


@pytest.fixture(scope="module")
def tiny_ssp(tmp_path_factory):
    with cosim.load_text(TINY) as diagram:
        return export_ssp(diagram, tmp_path_factory.mktemp("tiny") / "tiny.ssp", implementation="cs")


def unpacked(ssp, folder):
    """The SSP as a folder (an SSP may be one) and its SSD's root, to edit."""
    with zipfile.ZipFile(ssp) as archive:
        archive.extractall(folder)
    return folder, etree.parse(str(folder / "SystemStructure.ssd"))


def save(tree, folder):
    tree.write(str(folder / "SystemStructure.ssd"), xml_declaration=True, encoding="UTF-8")
    return folder


def first(tree, tag):
    return next(tree.getroot().iter(f"{SSD}{tag}"))


def test_the_parameter_set_reaches_the_fmus(tiny_ssp):
    with cosim.load(tiny_ssp) as diagram:
        result = diagram.simulate()
    t = result.time
    # the gain is stepped from the source's output at t_k, held over the step (co-simulation)
    expected = 3.0 * 2.0 * np.sin(2 * np.pi * np.maximum(t - 0.01, 0.0))
    assert np.max(np.abs(result["gain.y"].ravel()[1:] - expected[1:])) <= 1e-12


def test_a_linear_transformation_and_a_unit_conversion_apply_to_a_connection(tiny_ssp, tmp_path):
    folder, tree = unpacked(tiny_ssp, tmp_path / "t")
    connection = first(tree, "Connection")
    etree.SubElement(connection, f"{SSC}LinearTransformation", factor="2.0", offset="0.5")
    for connector in tree.getroot().iter(f"{SSD}Connector"):
        real = connector[0]
        if connector.get("name") == "y" and connector.getparent().getparent().get("name") == "source":
            real.set("unit", "rad")
        if connector.get("name") == "u":
            real.set("unit", "deg")
    units = tree.getroot().find(f"{SSD}Units")
    if units is None:
        units = etree.Element(f"{SSD}Units")
        tree.getroot().find(f"{SSD}System").addnext(units)
    for name, factor in (("rad", "1"), ("deg", repr(np.pi / 180))):
        unit = etree.SubElement(units, f"{SSC}Unit", name=name)
        etree.SubElement(unit, f"{SSC}BaseUnit", rad="1", factor=factor)
    with cosim.load(save(tree, folder)) as diagram:
        result = diagram.simulate()
    y = result["source.y"].ravel()
    # SSP 2.0, 4.6.1: the unit conversion (rad -> deg) first, then target = factor source + offset
    expected_u = 2.0 * np.degrees(y) + 0.5
    assert np.max(np.abs(result["gain.y"][1:].ravel() - 3.0 * expected_u[:-1])) <= 1e-9


@pytest.mark.parametrize("system_side", [None, ""], ids=["element absent", "element empty (OMSimulator)"])
def test_a_nested_system_passes_signals_through_its_connectors_and_takes_mapped_parameters(tiny_ssp, tmp_path,
                                                                                          system_side):
    """The system's own connector is the end without an element: the attribute left out, as the
    standard says, or empty, as OMSimulator writes it."""
    folder, tree = unpacked(tiny_ssp, tmp_path / "n")
    top = first(tree, "System")
    elements = top.find(f"{SSD}Elements")
    gain = next(c for c in elements if c.get("name") == "gain")
    inner = etree.SubElement(elements, f"{SSD}System", name="sub")
    connectors = etree.SubElement(inner, f"{SSD}Connectors")
    for name, kind in (("u_in", "input"), ("y_out", "output")):
        etree.SubElement(etree.SubElement(connectors, f"{SSD}Connector", name=name, kind=kind), f"{SSC}Real")
    etree.SubElement(inner, f"{SSD}Elements").append(gain)
    inner_links = etree.SubElement(inner, f"{SSD}Connections")
    own = {} if system_side is None else {"startElement": system_side}
    etree.SubElement(inner_links, f"{SSD}Connection", **own, startConnector="u_in", endElement="gain", endConnector="u")
    own = {} if system_side is None else {"endElement": system_side}
    etree.SubElement(inner_links, f"{SSD}Connection", startElement="gain", startConnector="y", endConnector="y_out",
                     **own)
    link = top.find(f"{SSD}Connections")[0]
    link.set("endElement", "sub")
    link.set("endConnector", "u_in")
    parameters = folder / "resources" / "parameters.ssv"  # hierarchical names follow the component
    parameters.write_text(parameters.read_text().replace('name="gain.', 'name="sub.gain.'))
    # a parameter set bound at the top, with a mapping that renames and scales (SSM)
    bindings = top.find(f"{SSD}ParameterBindings")
    binding = etree.SubElement(bindings, f"{SSD}ParameterBinding", source="resources/gain.ssv")
    etree.SubElement(binding, f"{SSD}ParameterMapping", source="resources/gain.ssm")
    (folder / "resources" / "gain.ssv").write_text(
        '<ssv:ParameterSet xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues" '
        'version="1.0" name="g"><ssv:Parameters><ssv:Parameter name="gain_value"><ssv:Real value="2.0"/>'
        '</ssv:Parameter></ssv:Parameters></ssv:ParameterSet>')
    (folder / "resources" / "gain.ssm").write_text(
        '<ssm:ParameterMapping xmlns:ssm="http://ssp-standard.org/SSP1/SystemStructureParameterMapping" '
        'xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon" version="1.0">'
        '<ssm:MappingEntry source="gain_value" target="sub.gain.gain.k">'
        '<ssc:LinearTransformation factor="5.0" offset="1.0"/></ssm:MappingEntry></ssm:ParameterMapping>')
    with cosim.load(save(tree, folder)) as diagram:
        assert diagram.block_parameters()["sub__gain"]["gain.k"] == 11.0  # 5 x 2 + 1, over parameters.ssv
        result = diagram.simulate()
    y = result["source.y"].ravel()
    assert np.max(np.abs(result["sub__gain.y"].ravel()[1:] - 11.0 * y[:-1])) <= 1e-12


def test_an_inline_mapping_sets_several_targets_from_one_value_and_leaves_out_what_it_does_not_map(tiny_ssp,
                                                                                                     tmp_path):
    """OMSimulator's forms: a mapping held inline, one parameter mapped onto several variables, a
    parameter set of which the mapping uses a part (the rest names nothing: left out under a
    mapping), units in brackets ('[m]')."""
    folder, tree = unpacked(tiny_ssp, tmp_path / "m")
    top = first(tree, "System")
    binding = etree.SubElement(top.find(f"{SSD}ParameterBindings"), f"{SSD}ParameterBinding")
    values = etree.fromstring(
        '<ssd:ParameterValues xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription" '
        'xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues"><ssv:ParameterSet version="1.0" '
        'name="product"><ssv:Parameters>'
        '<ssv:Parameter name="level"><ssv:Real value="4.0"/></ssv:Parameter>'
        '<ssv:Parameter name="rate"><ssv:Real unit="[Hz]" value="2.0"/></ssv:Parameter>'
        '<ssv:Parameter name="product.part.radius"><ssv:Real unit="[m]" value="0.005"/></ssv:Parameter>'
        '</ssv:Parameters></ssv:ParameterSet></ssd:ParameterValues>')
    mapping = etree.fromstring(
        '<ssd:ParameterMapping xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription" '
        'xmlns:ssm="http://ssp-standard.org/SSP1/SystemStructureParameterMapping" '
        'xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon"><ssm:ParameterMapping version="1.0">'
        '<ssm:MappingEntry source="level" target="gain.gain.k"/>'
        '<ssm:MappingEntry source="level" target="source.source.amplitude">'
        '<ssc:LinearTransformation factor="0.25" offset="0.0"/></ssm:MappingEntry>'
        '<ssm:MappingEntry source="rate" target="source.source.frequency_hz"/>'
        '</ssm:ParameterMapping></ssd:ParameterMapping>')
    binding.extend([values, mapping])
    with cosim.load(save(tree, folder)) as diagram:
        parameters = diagram.block_parameters()
        result = diagram.simulate()
    assert parameters["gain"]["gain.k"] == 4.0 and parameters["source"]["source.amplitude"] == 1.0
    assert parameters["source"]["source.frequency_hz"] == 2.0  # 2 [Hz]
    assert np.max(np.abs(result["source.y"] - np.sin(2 * np.pi * 2.0 * result.time))) <= 1e-12
    assert np.max(np.abs(result["gain.y"][1:] - 4.0 * result["source.y"][:-1])) <= 1e-12


def test_a_parameter_bound_to_a_system_connector_reaches_the_fmu_through_the_connections_transformation(
        tiny_ssp, tmp_path):
    """k_top = 3 at the system, connected to gain.k with factor 2 and offset 1: gain.k = 7, over
    the value the parameter set gives gain.k itself (the connection decides)."""
    folder, tree = unpacked(tiny_ssp, tmp_path / "p")
    top = first(tree, "System")
    connectors = top.find(f"{SSD}Connectors")
    if connectors is None:
        connectors = etree.Element(f"{SSD}Connectors")
        top.insert(0, connectors)
    etree.SubElement(etree.SubElement(connectors, f"{SSD}Connector", name="k_top", kind="parameter"), f"{SSC}Real")
    gain = next(c for c in top.find(f"{SSD}Elements") if c.get("name") == "gain")
    etree.SubElement(etree.SubElement(gain.find(f"{SSD}Connectors"), f"{SSD}Connector", name="gain.k",
                                      kind="parameter"), f"{SSC}Real")
    link = etree.SubElement(top.find(f"{SSD}Connections"), f"{SSD}Connection", startElement="",
                            startConnector="k_top", endElement="gain", endConnector="gain.k")
    etree.SubElement(link, f"{SSC}LinearTransformation", factor="2.0", offset="1.0")
    parameters = folder / "resources" / "parameters.ssv"
    parameters.write_text(parameters.read_text().replace(
        "<ssv:Parameters>", '<ssv:Parameters><ssv:Parameter name="k_top"><ssv:Real value="3.0"/></ssv:Parameter>', 1))
    with cosim.load(save(tree, folder)) as diagram:
        assert diagram.block_parameters()["gain"]["gain.k"] == 7.0


def test_a_run_of_an_ssp_extracts_each_fmu_once(tiny_ssp, monkeypatch):
    extracted = []
    original = ExtractedFmu.__init__

    def counting(self, path):
        extracted.append(Path(path).name)
        original(self, path)
    monkeypatch.setattr(ExtractedFmu, "__init__", counting)
    with cosim.load(tiny_ssp) as diagram:
        diagram.simulate()
    assert sorted(extracted) == ["gain.fmu", "source.fmu"]  # by the blocks that run them, not by the importer


def without_any_step(tiny_ssp, folder):
    """The tiny SSP with no step anywhere: none in the SSD's annotations, none in its FMUs."""
    folder, tree = unpacked(tiny_ssp, folder)
    for element in tree.getroot().iter():
        for attribute in ("baseStepSize", "stepSize", "fixedStepSize", "step"):
            element.attrib.pop(attribute, None)
    save(tree, folder)
    for fmu in (folder / "resources").glob("*.fmu"):
        with zipfile.ZipFile(fmu) as archive:
            members = {info.filename: archive.read(info) for info in archive.infolist()}
        description = etree.fromstring(members["modelDescription.xml"])
        for experiment in description.iter("DefaultExperiment"):
            experiment.attrib.pop("stepSize", None)
        members["modelDescription.xml"] = etree.tostring(description, xml_declaration=True, encoding="UTF-8")
        with zipfile.ZipFile(fmu, "w", zipfile.ZIP_DEFLATED) as archive:
            for name, data in members.items():
                archive.writestr(name, data)
    return folder


def test_an_ssp_without_a_step_takes_it_from_the_overrides_as_any_diagram_does(tiny_ssp, tmp_path):
    folder = without_any_step(tiny_ssp, tmp_path / "stepless")
    with pytest.raises(cosim.DiagramError, match=r"gives no step size .* --set simulation.step="):
        cosim.load(folder)
    with pytest.raises(cosim.DiagramError, match=r"simulation.step"):
        cosim.load(folder, ["simulation.step=fast"])
    with cosim.load(folder, ["simulation.step=0.02"]) as diagram:
        result = diagram.simulate()
    assert result.time[1] == pytest.approx(0.02) and result.time[-1] == pytest.approx(0.5)
    with pytest.raises(SspError, match="gives no step size"):
        import_ssp(folder, tmp_path / "imported" / "diagram.yaml")


SYSTEM_OF_CONNECTORS = """<?xml version="1.0" encoding="UTF-8"?>
<ssd:SystemStructureDescription xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon"
    xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription"
    xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues" name="connectors" version="1.0">
  <ssd:System name="root">
    <ssd:Connectors>
      <ssd:Connector name="C1" kind="input"><ssc:Real/></ssd:Connector>
      <ssd:Connector name="free" kind="input"><ssc:Real/></ssd:Connector>
    </ssd:Connectors>
    <ssd:ParameterBindings>
      <ssd:ParameterBinding>
        <ssd:ParameterValues>
          <ssv:ParameterSet version="1.0" name="values">
            <ssv:Parameters>
              <ssv:Parameter name="C1"><ssv:Real value="-10.5"/></ssv:Parameter>
              <ssv:Parameter name="inner.k"><ssv:Real value="3"/></ssv:Parameter>
            </ssv:Parameters>
          </ssv:ParameterSet>
        </ssd:ParameterValues>
      </ssd:ParameterBinding>
    </ssd:ParameterBindings>
    <ssd:Elements>
      <ssd:System name="inner">
        <ssd:Connectors>
          <ssd:Connector name="k" kind="parameter"><ssc:Real/></ssd:Connector>
          <ssd:Connector name="u" kind="input"><ssc:Real/></ssd:Connector>
        </ssd:Connectors>
      </ssd:System>
    </ssd:Elements>
    <ssd:Connections>
      <ssd:Connection startConnector="C1" endElement="inner" endConnector="u">
        <ssc:LinearTransformation factor="2" offset="1"/>
      </ssd:Connection>
    </ssd:Connections>
  </ssd:System>
  <ssd:DefaultExperiment startTime="0" stopTime="0.5"/>
</ssd:SystemStructureDescription>
"""


def test_a_system_of_connectors_only_runs_and_records_their_values(tmp_path):
    """OMSimulator's test SSPs of no FMU (importStartValues, importParameterMapping...): each
    system connector no component drives holds its bound value, the value carried to it through
    a connection, or 0.0, recorded as a Constant named by its path."""
    (tmp_path / "SystemStructure.ssd").write_text(SYSTEM_OF_CONNECTORS)
    with cosim.load(tmp_path, ["simulation.step=0.1"]) as diagram:
        result = diagram.simulate()
    final = {name: float(result[name][-1]) for name in result.signals}
    assert final == {"C1.y": -10.5, "free.y": 0.0, "inner__k.y": 3.0, "inner__u.y": 2 * -10.5 + 1}
    assert result.time[-1] == pytest.approx(0.5)


def bad(tiny_ssp, tmp_path, edit):
    folder, tree = unpacked(tiny_ssp, tmp_path / "bad")
    edit(folder, tree)
    return folder


def test_a_connection_to_a_connector_that_does_not_exist_is_named(tiny_ssp, tmp_path):
    folder = bad(tiny_ssp, tmp_path, lambda f, t: (first(t, "Connection").set("endConnector", "v"), save(t, f)))
    with pytest.raises(SspError, match=r"SystemStructure.ssd:\d+: connection source.y -> gain.v: "
                                       r"'gain' has no connector 'v'"):
        cosim.load(folder)


def test_a_parameter_for_an_unknown_variable_is_named_with_its_file_and_line(tiny_ssp, tmp_path):
    def edit(folder, tree):
        ssv = folder / "resources" / "parameters.ssv"
        ssv.write_text(ssv.read_text().replace('name="gain.gain.k"', 'name="gain.gain.kk"'))
    with pytest.raises(SspError, match=r"parameters.ssv:\d+: parameter 'gain.kk': component 'gain'"):
        cosim.load(bad(tiny_ssp, tmp_path, edit))


def test_malformed_xml_names_the_file_line_and_column(tiny_ssp, tmp_path):
    def edit(folder, tree):
        path = folder / "SystemStructure.ssd"
        path.write_text(path.read_text().replace("</ssd:System>", "</ssd:Sys>"))
    with pytest.raises(SspError, match=r"SystemStructure.ssd:\d+:\d+: malformed XML"):
        cosim.load(bad(tiny_ssp, tmp_path, edit))


def test_an_ssd_the_schema_refuses_is_named_with_the_line(tiny_ssp, tmp_path):
    folder = bad(tiny_ssp, tmp_path, lambda f, t: (first(t, "Connection").set("colour", "red"), save(t, f)))
    with pytest.raises(SspError, match=r"not valid against the SSP schema:\n  .*SystemStructure.ssd:\d+: .*colour"):
        cosim.load(folder)


def test_an_archive_without_an_ssd_is_refused(tmp_path):
    path = tmp_path / "empty.ssp"
    with zipfile.ZipFile(path, "w") as archive:
        archive.writestr("resources/readme.txt", "no system here")
    with pytest.raises(SspError, match="no SystemStructure.ssd at the archive's root"):
        cosim.load(path)


def test_paths_that_leave_the_archive_are_refused(tiny_ssp, tmp_path):
    escaping = tmp_path / "escaping.ssp"
    shutil.copyfile(tiny_ssp, escaping)
    with zipfile.ZipFile(escaping, "a") as archive:
        archive.writestr("../outside.txt", "x")
    with pytest.raises(SspError, match="the path leaves the SSP's folder"):
        cosim.load(escaping)
    folder = bad(tiny_ssp, tmp_path, lambda f, t: (
        next(c for c in t.getroot().iter(f"{SSD}Component")).set("source", "../../tiny/gain.fmu"), save(t, f)))
    with pytest.raises(SspError, match=r"SystemStructure.ssd:\d+: refusing source '../../tiny/gain.fmu'"):
        cosim.load(folder)


def test_what_the_master_cannot_honour_is_refused_by_element_and_line(tiny_ssp, tmp_path):
    def edit(folder, tree):
        first(tree, "Component").set("type", "application/x-ssp-definition")  # a nested SSD
        save(tree, folder)
    with pytest.raises(SspError, match=r"SystemStructure.ssd:\d+: Component is not supported: component 'source' "
                                       r"has type 'application/x-ssp-definition'"):
        cosim.load(bad(tiny_ssp, tmp_path, edit))


def test_the_cli_says_it_in_one_line_with_exit_code_2(tiny_ssp, tmp_path, capsys):
    folder = bad(tiny_ssp, tmp_path, lambda f, t: (first(t, "Connection").set("endConnector", "v"), save(t, f)))
    assert main(["run", str(folder), "--out", str(tmp_path / "out"), "--no-progress"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) <= 2 and "SystemStructure.ssd:" in err[0] and "no connector 'v'" in err[0]
