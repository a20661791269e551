"""The paper's diagram exported as an SSP, read back by us, by FMPy and by libcosim."""

from __future__ import annotations

import zipfile

import numpy as np
import pytest
from lxml import etree

import cosim
from cosim.cli import main
from cosim.ssp.documents import schema_errors
from cosim.ssp.exporting import export_ssp
from tests.conftest import DIAGRAMS
from tests.fmu.exporting.test_export import PLANT_ALONE

PAPER = DIAGRAMS / "gierlak2019.yaml"
#: the arm on the surface (reaction) under a fixed torque, 1 s
PLANT_UNDER_TORQUE = PLANT_ALONE.replace("FORCE", "reaction").replace("t_end: 5.0", "t_end: 1.0")


@pytest.fixture(scope="module")
def paper_ssp(tmp_path_factory):
    """``cosim export-ssp diagrams/gierlak2019.yaml -o gierlak2019.ssp``: one FMU per block."""
    out = tmp_path_factory.mktemp("ssp") / "gierlak2019.ssp"
    assert main(["export-ssp", str(PAPER), "-o", str(out)]) == 0
    return out


def test_every_document_written_validates_against_the_ssp_schemas(paper_ssp):
    with zipfile.ZipFile(paper_ssp) as archive:
        names = archive.namelist()
        documents = {n: etree.fromstring(archive.read(n)) for n in names if n.endswith((".ssd", ".ssv"))}
    assert "SystemStructure.ssd" in names and "resources/parameters.ssv" in names
    assert {n for n in names if n.endswith(".fmu")} == {f"resources/{b}.fmu" for b in
                                                       ("arm", "surface", "motion", "force", "controller",
                                                        "desired_depth")}
    for name, root in documents.items():
        assert schema_errors(root, name) == []
    parameters = documents["resources/parameters.ssv"]
    names = {p.get("name") for p in parameters.iter("{*}Parameter")}
    # component.variable; the exported FMUs name their parameters block.parameter
    assert {"arm.arm.a1", "arm.arm.l2", "surface.surface.Ke", "surface.surface.mu"} <= names
    values = {p.get("name"): float(p[0].get("value")) for p in parameters.iter("{*}Parameter")
              if etree.QName(p[0]).localname == "Real"}
    assert values["surface.surface.Ke"] == 1333.0 and values["surface.surface.mu"] == 0.04


def test_run_as_an_ssp_it_follows_the_native_diagram_to_rounding(paper_ssp):
    # model exchange components: the master integrates every FMU's states with RK4 as it does the
    # native blocks; only the order of floating-point operations differs (measured 2.5e-16 m)
    with cosim.load(paper_ssp, ["simulation.t_end=3"]) as diagram:
        ssp = diagram.simulate()
    native = cosim.load(PAPER, ["simulation.t_end=3"]).simulate()
    assert ssp.status == "completed" and ssp.time.size == native.time.size
    assert np.max(np.abs(ssp["arm.c"] - native["arm.c"])) <= 1e-9
    assert np.max(np.abs(ssp["surface.F_n"] - native["surface.F_n"])) <= 1e-6
    assert np.max(np.abs(ssp["controller.u"] - native["controller.u"])) <= 1e-6
    assert np.ptp(native["arm.c"][:, 0]) > 1e-4  # it moved


def test_cosim_run_of_the_ssp_is_the_imported_yaml_diagram(paper_ssp, tmp_path):
    yaml_path = tmp_path / "imported" / "gierlak2019.yaml"
    assert main(["import-ssp", str(paper_ssp), "-o", str(yaml_path)]) == 0
    assert (yaml_path.parent / "fmus" / "controller.fmu").is_file()
    a = cosim.run(paper_ssp, overrides=["simulation.t_end=0.5"])
    b = cosim.run(yaml_path, overrides=["simulation.t_end=0.5"])
    assert a.status == b.status == "completed"
    assert np.array_equal(a.data, b.data)


def test_fmpy_reads_the_ssp(paper_ssp):
    from fmpy.ssp.ssd import read_ssd

    ssd = read_ssd(str(paper_ssp))
    assert [e.name for e in ssd.system.elements] == ["arm", "surface", "motion", "force", "controller",
                                                      "desired_depth"]
    with cosim.load(PAPER) as diagram:  # one SSD connection per connected element
        elements = sum(diagram.output_port(c.source).size if c.source.index is None else 1
                       for c in diagram.connections)
    # 27 written, 6 derived (the surface's ddc_free[2] and mobility[4]: other tools need them written)
    assert len(ssd.system.connections) == elements == 33


def libcosim_plant_c(ssp, steps: int) -> np.ndarray:
    """libcosim (``libcosimpy``) stepping the SSP at 1 ms: component ``plant``'s c[1], c[2] after each step."""
    import libcosimpy.CosimExecution as libcosim
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver

    log_output_level(CosimLogLevel.ERROR)
    execution = libcosim.CosimExecution.from_ssp_file(ssp_path=str(ssp), step_size=1_000_000)  # ns
    observer = CosimObserver.create_last_value()
    execution.add_observer(observer=observer)
    plant = execution.slave_index_from_instance_name("plant")
    refs = {v.name.decode(): v.reference for v in execution.slave_variables(plant)}
    c = []
    for _ in range(steps):
        assert execution.step()
        c.append(observer.last_real_values(plant, [refs["c[1]"], refs["c[2]"]]))
    return np.array(c)


def test_libcosim_runs_the_exported_ssp_as_we_do(tmp_path):
    with cosim.load_text(PLANT_UNDER_TORQUE) as native:
        out = export_ssp(native, tmp_path / "plant.ssp", groups={"plant": ["arm", "surface"]}, implementation="cs")
    c = libcosim_plant_c(out, 1000)
    with cosim.load(out) as diagram:
        ours = diagram.simulate()
    assert ours.status == "completed"
    # the same co-simulation (both units stepped from the values at t_k); libcosim's times come
    # from integer nanoseconds, so the plant's events, located inside doStep to 1e-10 s, land a
    # few last bits apart: measured 6.3e-12 m (2.8e-16 m for the paper without events)
    assert np.max(np.abs(c - ours["plant.c"][1:])) <= 1e-10
    assert np.ptp(ours["plant.c"][:, 0]) > 1e-5


@pytest.mark.parametrize("interface", ["me", "cs"])
def test_a_diagram_of_one_fmu_and_no_connections_exports_a_valid_ssp_that_runs_as_it(tmp_path, interface):
    from tests.fmu.models import BOUNCING_BALL, build_fmu

    ball = build_fmu(BOUNCING_BALL, tmp_path / "BouncingBall.fmu")
    diagram = cosim.load_text(f"diagram: ball\nblocks:\n  ball: {{type: fmu, path: {ball}, interface: {interface}}}\n"
                              "simulation: {t_end: 1.0, step: 0.001}\n")
    ssp = export_ssp(diagram, tmp_path / "ball.ssp")  # the schema checks what it writes, or it raises
    with zipfile.ZipFile(ssp) as archive:
        root = etree.fromstring(archive.read("SystemStructure.ssd"))
    assert schema_errors(root, "SystemStructure.ssd") == []
    assert not list(root.iter("{*}Connections"))
    with cosim.load(ssp) as again:
        result = again.simulate()
    assert result.status == "completed"
    assert np.array_equal(result["ball.h"], diagram.simulate()["ball.h"])


def test_a_diagram_with_a_step_exports_as_an_ssp_that_runs_as_it(tmp_path):
    """``diagrams/spring_mass.yaml``: the Step becomes an FMU whose switch is a time event (on
    the grid here, so the master's Step and the FMU's switch agree), ``plant.y[0]`` a connection
    of one element."""
    with cosim.load(DIAGRAMS / "spring_mass.yaml", ["simulation.t_end=2"]) as diagram:
        native = diagram.simulate()
        ssp = export_ssp(diagram, tmp_path / "spring_mass.ssp")
    with cosim.load(ssp) as again:
        result = again.simulate(t_end=2.0)
    assert result.status == "completed"
    np.testing.assert_allclose(result["scale.y"], native["scale.y"], rtol=0, atol=1e-12)


def test_fmpys_simulate_ssp_runs_the_co_simulation_export_as_we_do(tmp_path):
    """FMPy 0.3.32's ``simulate_ssp`` steps every component from the values of the step before
    (Jacobi, as our import runs co-simulation components) and records after each step the
    values at its end, against its start time; it starts every connector at 0.0 and reads no
    ParameterBindings, so a system whose connected values do not start at 0 sees zeros on its
    first step: the paper's controller would see q = 0, its kinematic singularity (README).
    ``diagrams/spring_mass.yaml`` starts at rest with the force off: equal to 1.8e-16 m over 3 s
    but the gain's first step, which FMPy feeds a 0.0."""
    from fmpy.ssp.simulation import simulate_ssp

    with cosim.load(DIAGRAMS / "spring_mass.yaml", ["simulation.t_end=3"]) as diagram:
        ssp = export_ssp(diagram, tmp_path / "spring_mass_cs.ssp", implementation="cs")
    with cosim.load(ssp, ["simulation.t_end=3"]) as again:
        ours = again.simulate()
    theirs = simulate_ssp(str(ssp), stop_time=3.0, step_size=1e-3)
    assert len(theirs) == len(ours.time) and theirs["time"][-1] == pytest.approx(3.0)
    for signal in ("plant.y", "force.y"):
        assert np.max(np.abs(theirs[signal][:-1] - ours[signal][1:])) <= 1e-15, signal
    assert np.max(np.abs(theirs["scale.y"][1:-1] - ours["scale.y"][2:])) <= 1e-13
    assert theirs["scale.y"][0] == 0.0 != ours["scale.y"][1]  # its zero start, not ours
    assert np.ptp(ours["plant.y"]) > 0.05 and np.ptp(ours["force.y"]) > 0  # the step at 1 s moves it


def test_an_fmu_blocks_connectors_keep_their_types_and_its_given_inputs_their_start_values(tmp_path):
    """An Integer or Boolean variable is an Integer or Boolean connector (OMSimulator cannot read
    one declared Real: 'Unknown signal'), and a start value the block gives an input is in the
    SSV (OMSimulator's SSVs give inputs start values; the import keeps them as block params)."""
    from tests.fmu.models import TICKER, build_fmu

    ticker = build_fmu(TICKER, tmp_path / "Ticker.fmu")
    diagram = cosim.load_text(f"diagram: ticks\nblocks:\n  ticker: {{type: fmu, path: {ticker}, interface: cs, "
                              "params: {gain: 3, start_count: 2, enable: true}}\n"
                              "simulation: {t_end: 1.0, step: 0.01}\n")
    ssp = export_ssp(diagram, tmp_path / "ticks.ssp")
    with zipfile.ZipFile(ssp) as archive:
        ssd = etree.fromstring(archive.read("SystemStructure.ssd"))
        ssv = etree.fromstring(archive.read("resources/parameters.ssv"))
    typed = {c.get("name"): etree.QName(c[0]).localname for c in ssd.iter("{*}Connector")}
    assert typed == {"w[1]": "Real", "w[2]": "Real", "gain": "Integer", "enable": "Boolean",
                     "count": "Integer", "positive": "Boolean"} | {k: "Real" for k in typed if k.startswith("y")}
    values = {p.get("name"): (etree.QName(p[0]).localname, p[0].get("value")) for p in ssv.iter("{*}Parameter")}
    assert values["ticker.gain"] == ("Integer", "3") and values["ticker.enable"] == ("Boolean", "true")
    assert values["ticker.start_count"] == ("Integer", "2")
    with cosim.load(ssp) as again:
        assert np.array_equal(again.simulate()["ticker.count"], diagram.simulate()["ticker.count"])
