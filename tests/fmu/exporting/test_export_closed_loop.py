"""The paper's whole closed loop (arm, surface, both profiles, the neural controller) exported as
one FMU: its directional derivatives are the exact Jacobian, and it runs as the native diagram."""

from __future__ import annotations

import ctypes

import fmpy
import numpy as np
import pytest
from fmpy.fmi2 import FMU2Model

import cosim
from fmu.exporting.export import export_fmu
from tests.conftest import DIAGRAMS

LOOP = ["arm", "surface", "motion", "force", "controller"]


@pytest.fixture(scope="module")
def loop_fmu(tmp_path_factory):
    return export_fmu(cosim.load(DIAGRAMS / "gierlak2019.yaml"), LOOP, tmp_path_factory.mktemp("loop") / "loop.fmu")


def test_its_directional_derivatives_equal_central_differences(loop_fmu):
    """At t = 6 s (the end point moving, the force ramped) and states perturbed off the start
    (the network's weights non-zero): d(derivatives, outputs)/d states, every column, against
    central differences, within 1e-6 of each row's largest entry (measured 7e-10)."""
    md = fmpy.read_model_description(str(loop_fmu))
    fmu = FMU2Model(guid=md.guid, unzipDirectory=fmpy.extract(str(loop_fmu)),
                    modelIdentifier=md.modelExchange.modelIdentifier, instanceName="loop")
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    while fmu.newDiscreteStates()[0]:
        pass
    fmu.enterContinuousTimeMode()
    derivatives = [v for v in md.modelVariables if v.derivative is not None]
    n = len(derivatives)
    assert n == 34  # the arm's 4, the controller's 30 weights
    rows = [v.valueReference for v in derivatives] + [v.variable.valueReference for v in md.outputs]
    start = (ctypes.c_double * n)()
    fmu.getContinuousStates(start, n)
    x = np.array(start[:]) + np.random.default_rng(3).normal(0.0, 0.05, n)
    fmu.setTime(6.0)

    def unknowns(state: np.ndarray) -> np.ndarray:
        fmu.setContinuousStates((ctypes.c_double * n)(*state), n)
        return np.array(fmu.getReal(rows))

    exact, differences = np.zeros((len(rows), n)), np.zeros((len(rows), n))
    for k, state in enumerate(derivatives):
        unknowns(x)
        exact[:, k] = fmu.getDirectionalDerivative(rows, [state.derivative.valueReference], [1.0])
        h = 1e-6 * max(1.0, abs(x[k]))
        step = np.eye(n)[k] * h
        differences[:, k] = (unknowns(x + step) - unknowns(x - step)) / (2 * h)
    fmu.terminate()
    fmu.freeInstance()
    scale = np.max(np.abs(differences), axis=1, keepdims=True)
    assert np.count_nonzero(exact) > 200
    assert np.all(np.abs(exact - differences) <= 1e-6 * np.where(scale > 0, scale, 1.0))


def test_the_loop_fmu_run_by_our_master_gives_the_native_diagram(loop_fmu):
    """Model exchange, our RK4 at 1 ms, the plant's switches located by the master in both."""
    native = cosim.load(DIAGRAMS / "gierlak2019.yaml", ["simulation.t_end=1"]).simulate()
    text = f"""
diagram: loop_fmu
blocks:
  loop: {{type: fmu, path: {loop_fmu}, interface: me}}
simulation: {{t_end: 1.0, step: 0.001, solver: rk4}}
"""
    with cosim.load_text(text) as diagram:
        result = diagram.simulate()
    assert result.status == "completed"
    assert np.max(np.abs(result["loop.c"] - native["arm.c"])) <= 1e-10
    assert np.max(np.abs(result["loop.F_n"] - native["surface.F_n"])) <= 1e-7
