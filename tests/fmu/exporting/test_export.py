"""FMU export: the plant (arm + surface) as an FMI 2.0 FMU that other tools load without Python."""

from __future__ import annotations

import shutil
import subprocess
import zipfile
from pathlib import Path

import fmpy
import numpy as np
import pytest
from fmpy.validation import validate_fmu

import cosim
from cosim.cli import main
from fmu.exporting.export import ExportError, export_fmu
from tests.conftest import DIAGRAMS, PYTHON_BLOCK_DIAGRAM

PLANT_ALONE = """
diagram: plant_alone
blocks:
  arm: {type: TwoLinkPlanarArm}
  surface: {type: FlexibleSurface, params: {force_on_arm: FORCE}}
  torque: {type: Constant, params: {value: [0.06, 0.035]}}
connections:
  - [torque.y, arm.u]
  - [surface.lam, arm.lam]
  - [arm.c, surface.c]
  - [arm.dc, surface.dc]
simulation: {t_end: 5.0, step: 0.001}
"""


@pytest.fixture(scope="module")
def plant_fmu(tmp_path_factory):
    """`cosim export-fmu diagrams/gierlak2019.yaml --blocks arm,surface -o plant.fmu`."""
    out = tmp_path_factory.mktemp("export") / "plant.fmu"
    assert main(["export-fmu", str(DIAGRAMS / "gierlak2019.yaml"), "--blocks", "arm,surface", "-o", str(out)]) == 0
    return out


def test_the_fmu_has_the_open_ports_the_parameters_and_a_complete_model_structure(plant_fmu):
    md = fmpy.read_model_description(str(plant_fmu))
    assert md.fmiVersion == "2.0" and md.coSimulation and md.modelExchange
    by_name = {v.name: v for v in md.modelVariables}
    assert [v.name for v in md.modelVariables if v.causality == "input"] == ["u[1]", "u[2]"]
    outputs = [v.name for v in md.modelVariables if v.causality == "output"]
    assert outputs == ["q[1]", "q[2]", "dq[1]", "dq[2]", "c[1]", "c[2]", "dc[1]", "dc[2]", "ddc_free[1]",
                       "ddc_free[2]", "mobility[1]", "mobility[2]", "mobility[3]", "mobility[4]", "lam[1]", "lam[2]",
                       "F_n", "dF_n"]
    a1, ke = by_name["arm.a1"], by_name["surface.Ke"]
    assert (a1.causality, a1.variability, float(a1.start), a1.unit) == ("parameter", "tunable", 0.036, "kg.m2")
    assert float(ke.start) == 1333.0 and ke.unit == "N/m" and ke.description
    assert float(by_name["arm.q_start[1]"].start) == pytest.approx(np.pi / 3)
    assert md.numberOfContinuousStates == 4 and len(md.derivatives) == 4
    deps = {u.variable.name: sorted(d.name for d in u.dependencies) for u in md.outputs}
    assert deps["c[2]"] == ["arm.q[1]", "arm.q[2]"]  # c depends on q only: no direct feedthrough from u
    # the torque acts on the end point's free acceleration, and through it on the tangential force that
    # holds the end point stuck (lam[1]); the normal force is the surface's deflection alone
    assert [name for name, d in deps.items() if "u[1]" in d] == ["ddc_free[1]", "ddc_free[2]", "lam[1]"]
    der = {u.variable.name: sorted(d.name for d in u.dependencies) for u in md.derivatives}
    assert "u[1]" in der["der(arm.dq[1])"] and der["der(arm.q[1])"] == ["arm.dq[1]"]
    assert len(md.initialUnknowns) >= 16 and all(u.dependencies is not None for u in md.initialUnknowns)


def after_events(result, name: str, times) -> np.ndarray:
    """fmpy's model-exchange result at ``times``: the value after the events at a time, interpolated."""
    t = result["time"]
    last = np.concatenate([np.diff(t) > 0, [True]])
    return np.interp(times, t[last], result[name][last])


def test_fmpy_validation_finds_no_problem_and_simulates_it_as_cs_and_me(plant_fmu, tmp_path):
    assert validate_fmu(str(plant_fmu)) == []
    start = {"u[1]": 0.06, "u[2]": 0.035}
    cs = fmpy.simulate_fmu(str(plant_fmu), fmi_type="CoSimulation", stop_time=1.0, output_interval=0.01,
                           start_values=start, output=["c[1]", "F_n"])
    me = fmpy.simulate_fmu(str(plant_fmu), fmi_type="ModelExchange", solver="Euler", step_size=1e-4, stop_time=1.0,
                           output_interval=0.01, start_values=start, output=["c[1]", "F_n"])
    assert len(cs) == 101 and len(me) > 101  # model exchange also records at its events
    assert np.isfinite(cs["F_n"]).all() and np.isfinite(me["F_n"]).all()
    assert abs(cs["c[1]"][5] - after_events(me, "c[1]", [0.05])[0]) < 1e-4


def libcosim_end_point(fmu, torque, t_end: float) -> np.ndarray:
    """c[1], c[2] of the plant FMU after libcosim (the Open Simulation Platform's master) stepped it
    at 1 ms to ``t_end`` (s) under the held ``torque`` (u[1], u[2])."""
    import libcosimpy.CosimExecution as libcosim
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver
    from libcosimpy.CosimSlave import CosimLocalSlave

    log_output_level(CosimLogLevel.ERROR)
    execution = libcosim.CosimExecution.from_step_size(step_size=1_000_000)  # ns
    index = execution.add_local_slave(local_slave=CosimLocalSlave(fmu_path=str(fmu), instance_name="plant"))
    refs = {v.name.decode(): v.reference for v in execution.slave_variables(index)}
    observer = CosimObserver.create_last_value()
    execution.add_observer(observer=observer)
    execution.real_initial_value(index, refs["u[1]"], float(torque[0]))
    execution.real_initial_value(index, refs["u[2]"], float(torque[1]))
    assert execution.simulate_until(target_time=int(round(t_end * 1e9)))
    return np.array(observer.last_real_values(index, [refs["c[1]"], refs["c[2]"]]))


def test_libcosim_loads_and_steps_it(tmp_path):
    native = cosim.load_text(PLANT_ALONE.replace("FORCE", "reaction"))
    fmu = export_fmu(native, ["arm", "surface"], tmp_path / "plant_reaction.fmu", interfaces=("cs",))
    c = libcosim_end_point(fmu, (0.06, 0.035), 1.0)
    reference = native.simulate(t_end=1.0)
    assert np.max(np.abs(np.array(c) - reference["arm.c"][-1])) <= 1e-9


@pytest.mark.parametrize("force", ["literal", "reaction"])
@pytest.mark.parametrize("interface", ["me", "cs"])
def test_the_fmu_alone_under_a_fixed_torque_matches_the_native_plant(tmp_path, force, interface):
    native = cosim.load_text(PLANT_ALONE.replace("FORCE", force))
    fmu = export_fmu(native, ["arm", "surface"], tmp_path / "plant.fmu")
    reference = native.simulate()
    text = f"""
diagram: plant_fmu
blocks:
  plant: {{type: fmu, path: {fmu}, interface: {interface}}}
  torque: {{type: Constant, params: {{value: [0.06, 0.035]}}}}
connections: [[torque.y, plant.u]]
simulation: {{t_end: 5.0, step: 0.001}}
"""
    with cosim.load_text(text) as diagram:
        result = diagram.simulate()
    assert result.status == "completed"
    # the FMU handles its events itself (its own event iteration and locator, a look
    # where a zero indicator goes as a time event): event times differ in the last bits, which the
    # literal plant (unstable, +24 1/s) amplifies: measured 1.3e-7 m (literal), 6.3e-12 m (reaction)
    # over 5 s; the native run's own error at this step is 4.6e-6 m (literal)
    bound = 1e-6 if force == "literal" else 1e-10
    assert np.max(np.abs(result["plant.c"] - reference["arm.c"])) <= bound
    assert np.max(np.abs(result["plant.q"] - reference["arm.q"])) <= 10 * bound
    assert np.max(np.abs(result["plant.F_n"] - reference["surface.F_n"])) <= bound * 1333
    assert np.ptp(reference["arm.c"][:, 1]) > (0.1 if force == "literal" else 1e-5)  # it moved


def test_the_archive_carries_its_c_sources_and_they_build_again(plant_fmu, tmp_path):
    with zipfile.ZipFile(plant_fmu) as archive:
        names = archive.namelist()
        archive.extractall(tmp_path)
    assert "binaries/linux64/plant.so" in names and "sources/plant.c" in names
    assert "sources/fmi2_runtime.c" in names and "sources/fmi2Functions.h" in names
    assert "sources/runtime_common.c" in names
    built = tmp_path / "rebuilt.so"
    done = subprocess.run([shutil.which("gcc") or "gcc", "-shared", "-fPIC", "-O2", "-o", str(built),
                           str(tmp_path / "sources" / "plant.c"), "-lm"], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    symbols = subprocess.run(["nm", "-D", str(built)], capture_output=True, text=True).stdout
    assert "fmi2DoStep" in symbols and "fmi2GetDerivatives" in symbols


def test_fmu_state_can_be_saved_serialised_and_restored(plant_fmu, tmp_path):
    from fmpy.fmi2 import FMU2Slave

    md = fmpy.read_model_description(str(plant_fmu))
    folder = fmpy.extract(str(plant_fmu), unzipdir=tmp_path / "x")
    vr = {v.name: v.valueReference for v in md.modelVariables}
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=folder, modelIdentifier=md.coSimulation.modelIdentifier)
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    fmu.setReal([vr["u[1]"], vr["u[2]"]], [0.06, 0.035])
    for k in range(100):
        fmu.doStep(k * 1e-3, 1e-3)
    saved = fmu.serializeFMUstate(fmu.getFMUstate())
    for k in range(100, 200):
        fmu.doStep(k * 1e-3, 1e-3)
    after = fmu.getReal([vr["c[1]"], vr["c[2]"]])
    fmu.setFMUstate(fmu.deSerializeFMUstate(saved))
    for k in range(100, 200):
        fmu.doStep(k * 1e-3, 1e-3)
    assert fmu.getReal([vr["c[1]"], vr["c[2]"]]) == after
    fmu.terminate()
    fmu.freeInstance()


def test_what_cannot_be_exported_says_which_block_and_why(tmp_path, capsys):
    path = str(DIAGRAMS / "gierlak2019.yaml")
    python_force = tmp_path / "python_force.yaml"
    python_force.write_text(PYTHON_BLOCK_DIAGRAM)
    assert main(["export-fmu", str(python_force), "--blocks", "force,plant", "-o", str(tmp_path / "x.fmu")]) == 2
    err = capsys.readouterr().err
    assert "block 'force' (ForceSource) has no exportable form" in err
    assert main(["export-fmu", path, "--blocks", "arm,wheel", "-o", str(tmp_path / "x.fmu")]) == 2
    assert "no block 'wheel'" in capsys.readouterr().err
    with cosim.load(DIAGRAMS / "sampled_pi_motor.yaml") as sampled:  # (sampled blocks alone export)
        with pytest.raises(ExportError, match="blocks controller run sampled and motor do not"):
            export_fmu(sampled, ["controller", "motor"], tmp_path / "y.fmu")
    assert not Path(tmp_path / "x.fmu").exists()


def test_the_exported_fmu_gives_exact_directional_derivatives_that_linearize_uses(tmp_path):
    from cosim.analysis.linearize import linearize

    native = cosim.load_text(PLANT_ALONE.replace("FORCE", "literal").replace(
        "arm: {type: TwoLinkPlanarArm}", "arm: {type: TwoLinkPlanarArm, params: {q0: [1.0, -0.8], dq0: [0.2, 0.1]}}"))
    fmu = export_fmu(native, ["arm", "surface"], tmp_path / "plant.fmu")
    assert fmpy.read_model_description(str(fmu)).modelExchange.providesDirectionalDerivative
    expected = linearize(native, ["torque.y"], ["arm.c", "surface.F_n"])
    text = f"""
diagram: plant_fmu
blocks:
  plant: {{type: fmu, path: {fmu}, interface: me}}
  torque: {{type: Constant, params: {{value: [0.06, 0.035]}}}}
connections: [[torque.y, plant.u]]
"""
    with cosim.load_text(text) as diagram:
        ours = linearize(diagram, ["torque.y"], ["plant.c", "plant.F_n"])
    assert ours.linearization["methods"]["plant"] == "FMU directional derivatives"
    for a, b in ((ours.A, expected.A), (ours.B, expected.B), (ours.C, expected.C), (ours.D, expected.D)):
        assert np.max(np.abs(a - b)) <= 1e-12 * max(1.0, np.max(np.abs(b)))


def test_an_fmu_without_directional_derivatives_is_differenced(fmus):
    from cosim.analysis.linearize import linearize

    text = f"""
diagram: msd
blocks:
  plant: {{type: fmu, path: {fmus["msd"]}, interface: me}}
  force: {{type: Constant, params: {{value: 0.0}}}}
connections: [[force.y, plant.F]]
"""
    with cosim.load_text(text) as diagram:
        sys = linearize(diagram, ["force.y"], ["plant.position"])
    assert sys.linearization["methods"]["plant"] == "central differences"
    assert np.max(np.abs(sys.A - [[0, 1], [-40, -0.4]])) <= 1e-6


def test_a_guard_fails_the_exported_fmu_where_the_engines_stop_with_the_blocks_message(tmp_path):
    text = """
diagram: ramp
blocks:
  ramp: {type: "tests.fmu.models:GuardedRamp", params: {rate: 1.0, limit: 0.5}}
simulation: {t_end: 1.0, step: 0.001}
"""
    native = cosim.load_text(text).simulate()
    assert native.status == "failed" and "x passed its limit" in native.message
    fmu = export_fmu(cosim.load_text(text), ["ramp"], tmp_path / "ramp.fmu")
    with cosim.load_text(f"diagram: f\nblocks:\n  ramp: {{type: fmu, path: {fmu}, interface: cs}}\n"
                         "simulation: {t_end: 1.0, step: 0.001}\n") as diagram:
        result = diagram.simulate()
    assert result.status == "failed" and "block 'ramp': x passed its limit: ramp.limit - ramp.x = " in result.message
    assert abs(result.time[-1] - native.time[-1]) <= 1e-3 + 1e-12
    with pytest.raises(Exception, match="fmi2DoStep"):  # another importer sees the failure too
        fmpy.simulate_fmu(str(fmu), stop_time=1.0, output_interval=0.001, fmi_type="CoSimulation")


def test_each_fmu_s_log_line_is_labelled_with_its_own_block(tmp_path):
    """fmpy's FMI 2.0 logger proxy keeps one Python logger per process (the last instance's):
    the messages are routed by the instance name the FMU sends, so the failing FMU's own line is
    in its error, under its name, however many FMUs run."""
    ramp = "diagram: ramp\nblocks:\n  ramp: {type: \"tests.fmu.models:GuardedRamp\", params: {rate: 1.0, limit: 5}}\n"
    fmu = export_fmu(cosim.load_text(ramp), ["ramp"], tmp_path / "ramp.fmu")
    text = f"""
diagram: two_ramps
blocks:
  early: {{type: fmu, path: {fmu}, interface: cs, params: {{ramp.limit: 0.3}}}}
  late: {{type: fmu, path: {fmu}, interface: cs, params: {{ramp.limit: 0.9}}}}
simulation: {{t_end: 1.0, step: 0.001}}
"""
    with cosim.load_text(text) as diagram:
        result = diagram.simulate(engine="interpreted")
    assert result.status == "failed" and "block 'early'" in result.message
    assert "[ERROR] early: block 'ramp': x passed its limit" in result.message
    assert "late:" not in result.message
