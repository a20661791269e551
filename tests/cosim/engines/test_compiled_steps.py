"""A step-controlled hybrid run's macro steps in compiled code (``cosim.engines.compiled_steps``):
the same step decisions (``cosim.engines.step_control``) and the same numbers, bit for bit, as the
Python master's macro steps around the same compiled kernel."""

from __future__ import annotations

import numpy as np
import pytest

import cosim
from cosim.engines.choose import generated_model
from cosim.engines.interpreted import Master
from fmu.exporting.export import export_fmu
from fmu.importing.block import FmuBlock
from tests.conftest import DIAGRAMS
from tests.cosim.engines.conftest import LOOP, NATIVE, with_capability_off


def _coupled(fmu) -> str:
    return LOOP.replace("PLANT", f"{{type: fmu, path: {fmu}, direct_feedthrough: false}}")


def _on_both(load, overrides: list[str]) -> dict[str, cosim.Result]:
    """The run with its macro steps on the Python master and in compiled code (the same kernel)."""
    runs = {}
    for compiled in (False, True):
        with load(overrides) as diagram:
            master = Master(diagram, diagram.simulation, kernel=generated_model(diagram, "hybrid"),
                            compiled_steps=compiled)
            runs["compiled" if compiled else "python"] = master.run()
    return runs


def _same(runs: dict[str, cosim.Result]) -> None:
    python, compiled = runs["python"], runs["compiled"]
    assert python.status == compiled.status == "completed", compiled.message
    assert python.info["external_blocks_stepped_by"] == "Python master"
    assert compiled.info["external_blocks_stepped_by"] == "compiled loop"
    assert python.info["step_control"] == compiled.info["step_control"]  # accepted, rejected, ... alike
    assert np.array_equal(python.time, compiled.time) and np.array_equal(python.data, compiled.data)


@pytest.mark.parametrize("order", [0, 1, 2])
@pytest.mark.parametrize("tolerance", [1e-3, 1e-4, 1e-6])
def test_compiled_macro_steps_take_the_python_masters_steps_to_the_same_bits(plant_fmu, tolerance, order):
    runs = _on_both(lambda extra: cosim.load_text(_coupled(plant_fmu), overrides=extra),
                    [f"simulation.step_control.tolerance={tolerance}", f"simulation.input_extrapolation={order}"])
    _same(runs)
    if tolerance == 1e-6:  # (measured: 758 accepted and 341 rejected held, 432 / 31 order 1, 204 / 1 order 2)
        assert runs["compiled"].info["step_control"]["rejected"] > 0


def test_auto_and_hybrid_take_the_compiled_macro_steps_and_say_so(plant_fmu):
    settings = ["simulation.step_control.tolerance=1e-6", "simulation.t_end=0.5", "simulation.input_extrapolation=1"]
    python = _on_both(lambda extra: cosim.load_text(_coupled(plant_fmu), overrides=extra), settings)["python"]
    for engine in ("auto", "hybrid"):
        with cosim.load_text(_coupled(plant_fmu), overrides=settings) as diagram:
            result = diagram.simulate(engine=engine)
        assert result.info["engine"] == "hybrid" and result.info["external_blocks_stepped_by"] == "compiled loop"
        assert result.info["step_control"] == python.info["step_control"]
        assert np.array_equal(result.data, python.data)
    with cosim.load_text(_coupled(plant_fmu), overrides=settings) as diagram:  # (the generated loops run no FMU)
        for engine in ("compiled", "python"):
            with pytest.raises(cosim.CosimError, match="runs no co-simulation unit, so nothing to step-control"):
                diagram.simulate(engine=engine)


def test_the_paper_with_the_co_simulation_plant_fmu_takes_the_same_steps_to_the_same_bits(tmp_path):
    fmu = tmp_path / "plant.fmu"
    with cosim.load(DIAGRAMS / "gierlak2019.yaml") as diagram:
        export_fmu(diagram, ["arm", "surface"], fmu)  # (as benchmarks/coupling_error.py does)
    for tolerance, order, largest in ((1e-4, 0, 1e-3), (1e-6, 1, 2.5e-4)):
        overrides = [f"plant.path={fmu}", "plant.interface=cs", "plant.solver_step=0.001", "simulation.t_end=0.3",
                     "simulation.step=0.001", f"simulation.input_extrapolation={order}",
                     f"simulation.step_control.tolerance={tolerance}", f"simulation.step_control.max_step={largest}"]
        runs = _on_both(lambda extra: cosim.load(DIAGRAMS / "gierlak2019_fmu_plant.yaml", extra), overrides)
        _same(runs)
        assert runs["compiled"].info["step_control"]["accepted"] > 300  # (measured: 611 held, 1,207 order 1)


@pytest.mark.parametrize("order", [1, 2])
def test_an_fmu_without_input_derivatives_takes_the_mean_of_its_extrapolated_inputs_alike(plant_fmu, tmp_path, order):
    """Extrapolated inputs of an FMU that does not interpolate them (canInterpolateInputs false) are
    set to the polynomial's mean over the step, in compiled code as on the Python master."""
    held = with_capability_off(plant_fmu, tmp_path / "held.fmu", "canInterpolateInputs")
    settings = ["simulation.step_control.tolerance=1e-6", f"simulation.input_extrapolation={order}"]
    runs = _on_both(lambda extra: cosim.load_text(_coupled(held), overrides=extra), settings)
    _same(runs)
    interpolated = _on_both(lambda extra: cosim.load_text(_coupled(plant_fmu), overrides=extra), settings)
    assert not np.array_equal(runs["compiled"].data, interpolated["compiled"].data)  # (the mean, not derivatives)


@pytest.mark.parametrize("order", [0, 1])
def test_an_fmi3_plant_takes_the_same_compiled_steps(tmp_path, order):
    """FMI 3.0 (fmi3GetFMUState / SetFMUState; no input derivatives: extrapolated inputs as their
    mean over the step)."""
    fmu = tmp_path / "plant3.fmu"
    with cosim.load_text(LOOP.replace("PLANT", NATIVE)) as diagram:
        export_fmu(diagram, ["plant"], fmu, fmi_version=3, interfaces=("cs",), solver_step=1e-4)
    runs = _on_both(lambda extra: cosim.load_text(_coupled(fmu), overrides=extra),
                    ["simulation.step_control.tolerance=1e-6", f"simulation.input_extrapolation={order}"])
    _same(runs)
    assert runs["compiled"].info["step_control"]["rejected"] > 0


def test_units_the_compiled_loop_cannot_call_are_stepped_by_the_python_master_which_says_why(plant_fmu, monkeypatch):
    monkeypatch.setattr(FmuBlock, "fmi2_slave", lambda self, started_by_master=False: None)
    with cosim.load_text(_coupled(plant_fmu), overrides=["simulation.step_control.tolerance=1e-5"]) as diagram:
        result = diagram.simulate()
    assert result.status == "completed" and result.info["engine"] == "hybrid"
    assert result.info["external_blocks_stepped_by"] == (
        "Python master (simulation.step_control: block 'plant' cannot be called from the compiled loop (not a "
        "co-simulation FMU with Real / Float64 ports and no direct feedthrough))")
