"""Inputs of co-simulation units extrapolated over a step (``simulation.input_extrapolation``,
cosim.engines.input_rates): as input derivatives into FMUs that take them (our exported FMI 2.0
ones follow them at every Runge-Kutta stage of their sub-steps), else as the step's mean."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

import cosim
from cosim.errors import CosimError
from fmu.exporting.export import export_fmu

#: a linear plant driven by a ramp (an integrator of a constant): its exact response is what the
#: master's RK4 computes when the input follows the ramp inside the step
RAMP = """
diagram: ramp
blocks:
  slope: {type: Constant, params: {value: SLOPE}}
  ramp: {type: Integrator, params: {x0: 0.5}}
  plant: PLANT
connections: [[slope.y, ramp.u], [ramp.y, plant.u]]
simulation: {t_end: 2.0, step: 0.01}
"""
NATIVE_PLANT = "{type: StateSpace, params: {A: [[0, 1], [-40.0, -0.4]], B: [[0], [1]], C: [[1, 0]], x0: [X0, 0]}}"

#: the same plant driven by a sine, directly (a source: its exact rate) or through a gain (a
#: feedthrough output: its rates by differences)
SINE = """
diagram: sine
blocks:
  wave: {type: Sine, params: {frequency_hz: 2.0, amplitude: 3.0}}
  gain: {type: Gain, params: {k: -1.5}}
  plant: PLANT
connections: CONNECTIONS
simulation: {t_end: 2.0, step: 0.01}
"""
BOUNDS = {2: 10, 3: 5}  # the factor order 1 gains at least (measured: see the test)
DIRECT, THROUGH_GAIN = "[[wave.y, plant.u], [wave.y, gain.u]]", "[[wave.y, gain.u], [gain.y, plant.u]]"


@pytest.fixture(scope="module", params=[2, 3])
def plant_fmu(request, tmp_path_factory):
    """The plant exported alone (FMI 2.0 takes input derivatives; FMI 3.0 has no such call)."""
    out = tmp_path_factory.mktemp("ramp") / f"plant{request.param}.fmu"
    text = RAMP.replace("SLOPE", "2.0").replace("PLANT", NATIVE_PLANT.replace("X0", "0.1"))
    with cosim.load_text(text) as diagram:
        export_fmu(diagram, ["plant"], out, fmi_version=request.param, interfaces=("cs",))
    return out, request.param


def _run(text: str, order: int, step: float = 0.01) -> cosim.Result:
    with cosim.load_text(text, overrides=[f"simulation.input_extrapolation={order}", f"simulation.step={step}"]) as d:
        return d.simulate()


def test_a_ramp_into_a_co_simulation_plant_gives_the_exact_response_with_input_derivatives(plant_fmu):
    path, version = plant_fmu
    if version == 3:
        pytest.skip("FMI 3.0 has no input derivatives (the mean path is tested below)")
    cases = [(slope, x0) for slope in (0.0, 2.0, -3.5) for x0 in (0.1, -1.0, 0.0)]
    exact, first_order = 0, 0
    for slope, x0 in cases:
        native = RAMP.replace("SLOPE", str(slope)).replace("PLANT", NATIVE_PLANT.replace("X0", str(x0)))
        fmu = RAMP.replace("SLOPE", str(slope)).replace("PLANT", f"{{type: fmu, path: {path}, params: "
                                                                 f"{{'plant.x_start[1]': {x0}}}}}")
        reference = _run(native, 0)
        followed, held = _run(fmu, 1), _run(fmu, 0)
        assert followed.status == held.status == "completed"
        assert followed.info["external_blocks_stepped_by"] == "Python master"  # (the C loop holds inputs)
        error = np.max(np.abs(followed["plant.y"] - reference["plant.y"]))
        exact += bool(error < 1e-14)
        held_error = np.max(np.abs(held["plant.y"] - reference["plant.y"]))
        # held over each step: a first-order error (halving the step halves it)
        halved = np.max(np.abs(_run(fmu, 0, 0.005)["plant.y"][::2] - reference["plant.y"]))
        first_order += bool(slope == 0.0 and held_error < 1e-14) or bool(held_error > 1e-4 and
                                                                         1.8 < held_error / halved < 2.2)
    assert exact == first_order == len(cases) == 9


@pytest.mark.parametrize("wiring", [DIRECT, THROUGH_GAIN], ids=["exact rates", "differences"])
def test_extrapolation_cuts_the_coupling_error_of_a_sine(plant_fmu, wiring):
    path, version = plant_fmu
    native = SINE.replace("PLANT", NATIVE_PLANT.replace("X0", "0.1")).replace("CONNECTIONS", wiring)
    text = SINE.replace("PLANT", f"{{type: fmu, path: {path}}}").replace("CONNECTIONS", wiring)
    reference = _run(native, 0)
    errors = [np.max(np.abs(_run(text, order)["plant.y"] - reference["plant.y"])) for order in (0, 1, 2)]
    # FMI 2.0: the derivatives followed at every stage; FMI 3.0: the step's mean value held.
    # Measured (max |y| error over 2 s, orders 0 / 1 / 2): exact rates 3.0e-3 / 1.6e-4 / 1.2e-5
    # (FMI 3.0: 3.0e-3 / 1.2e-4 / 4.7e-5); differences 4.6e-3 / 2.9e-4 / 4.1e-4 (FMI 3.0: 2.2e-4 /
    # 4.4e-4 at orders 1 / 2): the parabola through three past points extrapolates a sine no
    # better than the line here, so order 2 pays where the first derivative is exact
    assert errors[1] < errors[0] / BOUNDS[version], errors
    if wiring == DIRECT:
        assert errors[2] < errors[1] / 2, errors
    else:
        assert errors[2] < errors[0] / 5, errors


def test_a_sine_source_gives_its_exact_rate():
    with cosim.load_text(SINE.replace("PLANT", NATIVE_PLANT.replace("X0", "0.1")).replace("CONNECTIONS", DIRECT)) as d:
        wave, gain = d.blocks["wave"], d.blocks["gain"]
        (rate,) = wave.output_rates(0.1, np.zeros(0), ())
        assert rate[0] == pytest.approx(3.0 * 2 * np.pi * 2.0 * np.cos(2 * np.pi * 2.0 * 0.1), rel=1e-15)
        assert gain.output_rates(0.0, np.zeros(0), (np.array([1.0]),)) == [None]  # it reads an input


def test_the_setting_is_checked_and_a_wrong_order_named(tmp_path):
    text = RAMP.replace("SLOPE", "2.0").replace("PLANT", NATIVE_PLANT.replace("X0", "0.1"))
    with pytest.raises(CosimError, match="input_extrapolation: expected one of 0, 1, 2, got 3"):
        cosim.load_text(text, overrides=["simulation.input_extrapolation=3"])


#: fmpy's FMI 2.0 calls on an exported FMU, in a process of their own (fmpy's raw API with a
#: second copy of a binary the tests already loaded is not something to share a process with)
_RAW_CALLS = """
import sys, fmpy
from fmpy.fmi2 import FMU2Slave
path, folder = sys.argv[1:3]
description = fmpy.read_model_description(path)
assert description.coSimulation.canInterpolateInputs
fmu = FMU2Slave(guid=description.guid, unzipDirectory=fmpy.extract(path, folder),
                modelIdentifier=description.coSimulation.modelIdentifier)
fmu.instantiate()
fmu.setupExperiment(startTime=0.0)
fmu.enterInitializationMode()
fmu.exitInitializationMode()
u = next(v.valueReference for v in description.modelVariables if v.causality == "input")
fmu.setRealInputDerivatives([u], [1], [2.0])
fmu.setRealInputDerivatives([u], [2], [-1.0])
try:
    fmu.setRealInputDerivatives([u], [3], [1.0])
except Exception as error:
    print("refused:", error)
fmu.doStep(currentCommunicationPoint=0.0, communicationStepSize=0.01)
"""


def test_an_exported_fmu_takes_derivatives_of_orders_1_and_2_and_refuses_others(plant_fmu, tmp_path):
    path, version = plant_fmu
    if version == 3:
        pytest.skip("FMI 2.0 calls")
    done = subprocess.run([sys.executable, "-c", _RAW_CALLS, str(path), str(tmp_path / "x")], capture_output=True,
                          text=True, timeout=120)
    assert done.returncode == 0, done.stderr[-2000:]
    assert "order 3 (orders 1 and 2 are taken)" in done.stdout
    assert "refused: fmi2SetRealInputDerivatives failed with status 3 (error)" in done.stdout
