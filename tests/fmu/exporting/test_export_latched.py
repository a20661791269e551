"""Outputs latched as a co-simulation step ends (fmu.exporting.latched): what an importer reads
of them after setting new inputs at a communication point is their value as the step ended."""

from __future__ import annotations

import fmpy
import numpy as np
import pytest
from fmpy.fmi2 import FMU2Slave
from fmpy.validation import validate_fmu

import cosim
from fmu.exporting.export import ExportError, export_fmu

LEAD = """
diagram: lead
blocks:
  wave: {type: Sine, params: {frequency_hz: 1.0}}
  lead: {type: TransferFunction, params: {num: [1.0, 3.0], den: [1.0, 2.0]}}
connections: [[wave.y, lead.u]]
simulation: {t_end: 1.0, step: 0.01}
"""


def _slave(fmu, tmp_path, name):
    md = fmpy.read_model_description(str(fmu))
    slave = FMU2Slave(guid=md.guid, unzipDirectory=fmpy.extract(str(fmu), unzipdir=tmp_path / name),
                      modelIdentifier=md.coSimulation.modelIdentifier)
    slave.instantiate()
    slave.setupExperiment(startTime=0.0)
    return slave, {v.name: v.valueReference for v in md.modelVariables}, md


def test_a_latched_output_reads_as_the_step_ended_until_the_next_step(tmp_path):
    # y = x + u feeds through; latched, y after setting u(t_k) is y(t_k) under u(t_k-1), the value
    # the same FMU unlatched gives before the new input is set
    with cosim.load_text(LEAD) as diagram:
        plain = export_fmu(diagram, ["lead"], tmp_path / "plain.fmu", interfaces=("cs",))
        latched = export_fmu(diagram, ["lead"], tmp_path / "latched.fmu", latched_outputs=["y"])
    assert validate_fmu(str(latched)) == []
    (a, vr, _), (b, _, md) = _slave(plain, tmp_path, "a"), _slave(latched, tmp_path, "b")
    assert md.modelExchange is None
    output = next(o for o in md.outputs if o.variable.name == "y")
    assert output.dependencies == [] and "latched" in output.variable.description
    assert "u" in [d.name for d in next(u for u in md.initialUnknowns if u.variable.name == "y").dependencies]
    for slave in (a, b):
        slave.enterInitializationMode()
        slave.setReal([vr["u"]], [2.0])
    assert a.getReal([vr["y"]]) == b.getReal([vr["y"]])  # in Initialization Mode it follows the input
    for slave in (a, b):
        slave.exitInitializationMode()
    before, after = [], []
    for k in range(50):
        before.append(a.getReal([vr["y"]])[0])
        u = np.sin(0.3 * k)
        for slave in (a, b):
            slave.setReal([vr["u"]], [u])
        after.append(b.getReal([vr["y"]])[0])
        assert b.getDirectionalDerivative([vr["y"]], [vr["u"]], [1.0]) == [0.0]
        assert a.getDirectionalDerivative([vr["y"]], [vr["u"]], [1.0]) == [1.0]
        for slave in (a, b):
            slave.doStep(k * 0.01, 0.01)
    assert before == after and np.ptp(after) > 0.5
    for slave in (a, b):
        slave.terminate()
        slave.freeInstance()


def test_latching_is_refused_for_model_exchange_sampled_models_and_unknown_outputs(tmp_path):
    with cosim.load_text(LEAD) as diagram:
        with pytest.raises(ExportError, match="co-simulation only"):
            export_fmu(diagram, ["lead"], tmp_path / "me.fmu", interfaces=("me", "cs"), latched_outputs=["y"])
        with pytest.raises(ExportError, match="not outputs of the FMU"):
            export_fmu(diagram, ["lead"], tmp_path / "u.fmu", latched_outputs=["u"])
    with cosim.load_text(LEAD.replace("params: {num", "sample_time: 0.01, params: {num")) as diagram:
        with pytest.raises(ExportError, match="hold between its hits"):
            export_fmu(diagram, ["lead"], tmp_path / "s.fmu", latched_outputs=["y"])


def test_a_latched_output_of_an_fmi3_fmu_reads_as_the_step_ended(tmp_path):
    from fmpy.fmi3 import FMU3Slave

    with cosim.load_text(LEAD) as diagram:
        fmus = [export_fmu(diagram, ["lead"], tmp_path / f"{name}3.fmu", fmi_version=3, interfaces=("cs",),
                           latched_outputs=latched) for name, latched in (("plain", ()), ("latched", ["y"]))]
    slaves = []
    for fmu in fmus:
        md = fmpy.read_model_description(str(fmu))
        slave = FMU3Slave(guid=md.guid, unzipDirectory=fmpy.extract(str(fmu), unzipdir=tmp_path / fmu.stem),
                          modelIdentifier=md.coSimulation.modelIdentifier)
        slave.instantiate()
        slave.enterInitializationMode(startTime=0.0)
        slave.exitInitializationMode()
        slaves.append(slave)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    assert [o.dependencies for o in md.outputs if o.variable.name == "y"] == [[]]
    a, b = slaves
    before, after = [], []
    for k in range(50):
        before.append(a.getFloat64([vr["y"]])[0])
        for slave in slaves:
            slave.setFloat64([vr["u"]], [np.sin(0.3 * k)])
        after.append(b.getFloat64([vr["y"]])[0])
        for slave in slaves:
            slave.doStep(k * 0.01, 0.01)
    assert before == after and np.ptp(after) > 0.5
    for slave in slaves:
        slave.terminate()
        slave.freeInstance()
