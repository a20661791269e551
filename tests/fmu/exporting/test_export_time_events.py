"""Sources that switch at given times (a ``Step``) export as time events: the FMU states its next
switch with ``nextEventTime``, the importer steps onto it, and no solver stage on either side of it
sees the other value. ``diagrams/spring_mass.yaml`` (a force step into a mass-spring-damper, and
``plant.y[0]`` into a gain) exports whole."""

from __future__ import annotations

import fmpy
import numpy as np
import pytest
import scipy.linalg

import cosim
from cosim.cli import main
from fmu.exporting.export import ExportError, export_fmu
from tests.conftest import DIAGRAMS

K, D, X0, FINAL = 40.0, 0.4, 0.1, 2.0  # diagrams/spring_mass.yaml
T_END = 3.0


def exact_position(t: np.ndarray, t_step: float) -> np.ndarray:
    """x(t) of m x'' = F - k x - d x' (m = 1) from x = X0 at rest, F = FINAL from t_step on."""
    A = np.array([[0.0, 1.0], [-K, -D]])
    rest = np.array([FINAL / K, 0.0])  # the equilibrium under the force
    out = np.empty(t.size)
    for i, ti in enumerate(t):
        if ti < t_step:
            out[i] = (scipy.linalg.expm(A * ti) @ [X0, 0.0])[0]
        else:
            at_step = scipy.linalg.expm(A * t_step) @ [X0, 0.0]
            out[i] = (rest + scipy.linalg.expm(A * (ti - t_step)) @ (at_step - rest))[0]
    return out


@pytest.fixture(scope="module")
def spring_mass_fmus(tmp_path_factory):
    """`cosim export-fmu diagrams/spring_mass.yaml --blocks force,plant,scale --fmi 2|3`."""
    folder = tmp_path_factory.mktemp("spring_mass")
    paths = {}
    for version in ("2", "3"):
        paths[version] = folder / f"spring_mass{version}.fmu"
        assert main(["export-fmu", str(DIAGRAMS / "spring_mass.yaml"), "--blocks", "force,plant,scale",
                     "--fmi", version, "-o", str(paths[version])]) == 0
    return paths


@pytest.mark.parametrize("version", ["2", "3"])
def test_the_whole_spring_mass_diagram_exports_and_runs_in_fmpy_as_here(spring_mass_fmus, version):
    """Co-simulation: the master's run to rounding (the step at t = 1 s is on the grid, where
    the master's Step switches too); model exchange: fmpy's CVode at its defaults stops at the time
    event t = 1 s."""
    with cosim.load(DIAGRAMS / "spring_mass.yaml") as diagram:
        ours = diagram.simulate(t_end=T_END)
    cs = fmpy.simulate_fmu(str(spring_mass_fmus[version]), fmi_type="CoSimulation", stop_time=T_END,
                           step_size=0.001, output_interval=0.001)
    np.testing.assert_allclose(cs["scale_y"], ours["scale.y"].ravel(), rtol=0, atol=1e-12)
    me = fmpy.simulate_fmu(str(spring_mass_fmus[version]), fmi_type="ModelExchange", stop_time=T_END,
                           output_interval=0.01)
    events = me["time"][1:][np.diff(me["time"]) == 0.0]
    assert events.tolist() == [1.0]  # the time event, recorded before and after


@pytest.mark.parametrize("t_step", [0.0, 0.25, 1.0, 1.0003, 2.9995, 5.0])
@pytest.mark.parametrize("version", ["2", "3"])
def test_the_step_acts_at_its_time_in_both_interfaces_under_fmpy(spring_mass_fmus, version, t_step):
    """Against the exact solution, whatever t_step is (0, on the grid, between grid points, after
    the end): CVode at rtol 1e-10 and the CS FMU's RK4 sub-steps (which step onto t_step)."""
    path = str(spring_mass_fmus[version])
    params = {"force.t_step": t_step}
    me = fmpy.simulate_fmu(path, fmi_type="ModelExchange", stop_time=T_END, output_interval=0.01,
                           relative_tolerance=1e-10, start_values=params)
    keep = np.abs(me["time"] - t_step) > 1e-9
    np.testing.assert_allclose(me["plant_y"][keep], exact_position(me["time"][keep], t_step), rtol=0, atol=1e-7)
    cs = fmpy.simulate_fmu(path, fmi_type="CoSimulation", stop_time=T_END, step_size=0.01, output_interval=0.01,
                           start_values={**params, "solver_step": 2.5e-4})
    np.testing.assert_allclose(cs["plant_y"], exact_position(cs["time"], t_step), rtol=0, atol=1e-8)


def test_the_exported_fmu_back_in_a_diagram_switches_where_the_native_step_does(spring_mass_fmus, tmp_path):
    """Model exchange here: an FMU without event indicators has its time events handled at the
    first communication point at or after them, which is where the native Step switches (t_step
    between grid points)."""
    path = tmp_path / "fmu.yaml"
    path.write_text(f"diagram: back\nblocks:\n  sm: {{type: fmu, path: {spring_mass_fmus['2']}, interface: me, "
                    "params: {force.t_step: 0.4567}}\nconnections: []\nsimulation: {t_end: 3.0, step: 0.01}\n")
    with cosim.load(path) as diagram:
        result = diagram.simulate()
    with cosim.load(DIAGRAMS / "spring_mass.yaml", ["force.t_step=0.4567", "simulation.step=0.01"]) as diagram:
        native = diagram.simulate(t_end=3.0)
    np.testing.assert_allclose(result["sm.plant_y"], native["plant.y"], rtol=0, atol=1e-12)


def test_a_held_sine_is_a_sampled_fmu_alone_and_refused_with_a_continuous_block_by_name(tmp_path):
    path = tmp_path / "held_sine.yaml"
    path.write_text("diagram: held\nblocks:\n  s: {type: Sine, sample_time: 0.1}\n  k: {type: Gain}\n"
                    "connections:\n  - [s.y, k.u]\nsimulation: {t_end: 1.0, step: 0.01}\n")
    with cosim.load(path) as diagram:
        with pytest.raises(ExportError, match="blocks s run sampled and k do not"):
            export_fmu(diagram, ["s", "k"], tmp_path / "x.fmu")
        native = diagram.simulate()
        out = export_fmu(diagram, ["s"], tmp_path / "s.fmu")
    theirs = fmpy.simulate_fmu(str(out), stop_time=1.0, output_interval=0.01, output=["y"])
    # FMPy reads after each doStep: the value of the last hit (0.1 s apart), held between (the
    # hits' times, m * 0.1 there and k * 0.01 here, a last bit apart)
    assert np.max(np.abs(theirs["y"] - native["s.y"])) < 1e-15
    assert np.ptp(native["s.y"]) > 1.0 and np.all(native["s.y"][1:10] == 0.0)
