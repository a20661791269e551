"""The default exported plant (``cosim export-fmu diagrams/gierlak2019.yaml --blocks arm,surface``)
under held torques runs in other tools with their defaults (issue #25): fmpy's model exchange
(CVode) and co-simulation, libcosim, OMSimulator (model exchange with CVODE and co-simulation,
driven by a Lua script; these skip where ``OMSIMULATOR`` names no binary). Before, every one of
them stopped or stalled at 0.13 s under zero torque. The torques: the grid's corners, its centre
and five seeded draws, for both force signs."""

from __future__ import annotations

import os
import subprocess
from pathlib import Path

import fmpy
import numpy as np
import pytest

import cosim
from cosim.cli import main
from tests.conftest import DIAGRAMS
from tests.fmu.exporting.test_export import libcosim_end_point

PLANT = DIAGRAMS / "plant_held_torque.yaml"
RNG = np.random.default_rng(25)
TORQUES = [(0.0, 0.0), (0.3, 0.3), (-0.3, -0.3), (0.3, -0.3), (-0.3, 0.3),
           *(tuple(float(v) for v in np.round(RNG.uniform(-0.3, 0.3, 2), 4)) for _ in range(5))]
OMSIMULATOR = os.environ.get("OMSIMULATOR")


@pytest.fixture(scope="module", params=["literal", "reaction"])
def exported(request, tmp_path_factory):
    """The plant exported as ``cosim export-fmu`` does it (literal: diagrams/gierlak2019.yaml's own)."""
    force = request.param
    out = tmp_path_factory.mktemp("held") / f"plant_{force}.fmu"
    assert main(["export-fmu", str(DIAGRAMS / "gierlak2019.yaml"), "--blocks", "arm,surface", "-o", str(out),
                 "--set", f"surface.force_on_arm={force}"]) == 0
    return force, out


def native(force: str, torque, step: float = 2.5e-4, t_end: float = 10.0):
    return cosim.load(PLANT, [f"force_on_arm={force}", f"u1={torque[0]}", f"u2={torque[1]}",
                              f"simulation.t_end={t_end}"]).simulate(step=step)


def at_points(times, values, points) -> np.ndarray:
    """``values`` at the ``points`` that are among ``times`` (an importer's output grid and its events),
    the last row of a time (after its events); no interpolation."""
    index = {}
    for j, t in enumerate(times):
        index[round(t, 9)] = j
    return np.array([values[index[round(p, 9)]] for p in points])


@pytest.mark.parametrize("torque", TORQUES)
def test_fmpy_model_exchange_with_its_defaults_runs_10_s_and_agrees_with_the_native_run(exported, torque):
    """CVode at fmpy's defaults (its 20 ms output grid; the FMU's tolerance 1e-10), against the
    native run at 0.25 ms at the points both have. Measured: <= 2.1e-7 m (literal), 2.3e-9 m (reaction)."""
    force, fmu = exported
    run = fmpy.simulate_fmu(str(fmu), fmi_type="ModelExchange", stop_time=10.0, output=["c[1]", "c[2]"],
                            start_values={"u[1]": torque[0], "u[2]": torque[1]})
    assert run["time"][-1] == pytest.approx(10.0)
    reference = native(force, torque)
    common = np.intersect1d(np.round(run["time"], 9), np.round(reference.time, 9))
    assert len(common) > 400
    c = np.column_stack([at_points(run["time"], run[n], common) for n in ("c[1]", "c[2]")])
    assert np.max(np.abs(c - at_points(reference.time, reference["arm.c"], common))) <= 1e-6


@pytest.mark.parametrize("torque", TORQUES)
def test_fmpy_co_simulation_runs_10_s_and_equals_the_native_run_at_its_step(exported, torque):
    """The FMU's doStep is the engines' own runtime (sub-step, locator, modes anew at input jumps):
    against the native run at the same 1 ms, measured <= 8.6e-10 m."""
    force, fmu = exported
    run = fmpy.simulate_fmu(str(fmu), fmi_type="CoSimulation", stop_time=10.0, output_interval=0.001,
                            output=["c[1]", "c[2]"], start_values={"u[1]": torque[0], "u[2]": torque[1]})
    assert run["time"][-1] == pytest.approx(10.0)
    reference = native(force, torque, step=0.001)
    c = np.column_stack([np.interp(reference.time, run["time"], run[n]) for n in ("c[1]", "c[2]")])
    assert np.max(np.abs(c - reference["arm.c"])) <= 1e-8


def test_libcosim_steps_the_default_plant_10_s(exported):
    force, fmu = exported
    c = libcosim_end_point(fmu, (0.0, 0.0), 10.0)
    assert np.max(np.abs(c - native(force, (0.0, 0.0), step=0.001)["arm.c"][-1])) <= 1e-9


# -- OMSimulator ---------------------------------------------------------------------------------

LUA = """oms_setCommandLineOption("--suppressPath=true")
oms_setTempDirectory("{temp}")
oms_newModel("model")
oms_addSystem("model.root", {system})
oms_addSubModel("model.root.plant", "{fmu}")
oms_setResultFile("model", "{result}")
oms_setStopTime("model", 3.0)
{tolerance}
oms_instantiate("model")
oms_setReal("model.root.plant.u[1]", {u1!r})
oms_setReal("model.root.plant.u[2]", {u2!r})
oms_initialize("model")
oms_simulate("model")
oms_terminate("model")
oms_delete("model")
"""


def omsimulator(fmu: Path, torque, mode: str, folder: Path, tolerance: float | None = None) -> dict[str, np.ndarray]:
    """The plant run 3 s by OMSimulator from a Lua script (oms_setReal on its inputs): model exchange
    in a strongly coupled system (CVODE), or co-simulation in a weakly coupled one; its result file."""
    tag = f"{mode}_{tolerance}_{torque[0]}_{torque[1]}".replace(".", "p").replace("-", "m")
    script, result = folder / f"{tag}.lua", folder / f"{tag}.csv"
    system = "oms_system_sc" if mode == "me" else "oms_system_wc"
    tight = "" if tolerance is None else f'oms_setTolerance("model.root", {tolerance!r})'
    script.write_text(LUA.format(temp=folder / f"tmp_{tag}", system=system, fmu=fmu, result=result,
                                 u1=float(torque[0]), u2=float(torque[1]), tolerance=tight))
    done = subprocess.run([OMSIMULATOR, str(script)], capture_output=True, text=True, timeout=300, cwd=folder)
    assert done.returncode == 0 and "error" not in done.stdout.lower(), done.stdout[-2000:] + done.stderr[-2000:]
    data = np.genfromtxt(result, delimiter=",", names=True, deletechars="")
    return {name: data[name] for name in data.dtype.names}


@pytest.mark.skipif(not OMSIMULATOR, reason="OMSIMULATOR names no OMSimulator binary")
@pytest.mark.parametrize("mode", ["me", "cs"])
@pytest.mark.parametrize("torque", TORQUES)
def test_omsimulator_runs_the_plant_3_s_at_its_defaults_and_agrees_at_a_tight_tolerance(exported, torque, mode,
                                                                                         tmp_path):
    """At OMSimulator's defaults (CVODE's tolerance 1e-4) it runs without an error; at 1e-10 it
    agrees with the native run to 1e-5 m (before: model exchange stuck at 0.1299 s writing 9.8
    million event rows in 120 s, co-simulation 'events accumulate' at 0.1297 s)."""
    force, fmu = exported
    default = omsimulator(fmu, torque, mode, tmp_path)
    assert default["time"][-1] == pytest.approx(3.0)
    tight = omsimulator(fmu, torque, mode, tmp_path, tolerance=1e-10)
    reference = native(force, torque, t_end=3.0)
    names = [n for n in tight if n.split(".")[-1] in ("c[1]", "c[2]")]
    common = np.intersect1d(np.round(tight["time"], 9), np.round(reference.time, 9))
    assert len(common) > 100
    c = np.column_stack([at_points(tight["time"], tight[n], common) for n in sorted(names)])
    assert np.max(np.abs(c - at_points(reference.time, reference["arm.c"], common))) <= 1e-5
