"""An error-controlled communication step (``simulation.step_control``, cosim.engines.step_control):
step doubling on the coupling signals, rejected steps repeated from the saved state."""

from __future__ import annotations

import json
import zipfile

import numpy as np
import pytest

import cosim
import cosim.engines.step_control as step_control
from cosim.cli import main
from cosim.errors import CosimError
from fmu.exporting.export import export_fmu

#: a lightly damped plant as a co-simulation FMU in a loop with a native gain, driven by a sine
LOOP = """
diagram: coupled
blocks:
  wave: {type: Sine, params: {frequency_hz: 2.0, amplitude: 3.0}}
  error: {type: Sum, params: {signs: "+-"}}
  feedback: {type: Gain, params: {k: 20.0}}
  plant: PLANT
connections: [[wave.y, error.u1], [plant.y, feedback.u], [feedback.y, error.u2], [error.y, plant.u]]
simulation: {t_end: 2.0, step: 0.01}
"""
NATIVE = "{type: StateSpace, params: {A: [[0, 1], [-40.0, -0.4]], B: [[0], [1]], C: [[1, 0]], x0: [0.1, 0]}}"


@pytest.fixture(scope="module")
def plant_fmu(tmp_path_factory):
    out = tmp_path_factory.mktemp("plant") / "plant.fmu"
    with cosim.load_text(LOOP.replace("PLANT", NATIVE)) as diagram:
        export_fmu(diagram, ["plant"], out, interfaces=("cs",), solver_step=1e-4)
    return out


def _run(text: str, *overrides: str) -> cosim.Result:
    with cosim.load_text(text, overrides=list(overrides)) as diagram:
        return diagram.simulate()


def test_a_tighter_tolerance_takes_more_steps_and_comes_closer_to_the_native_loop(plant_fmu):
    native = _run(LOOP.replace("PLANT", NATIVE), "simulation.step=0.0001")
    coupled = LOOP.replace("PLANT", f"{{type: fmu, path: {plant_fmu}, direct_feedthrough: false}}")
    fixed = _run(coupled)
    errors, steps = [], []
    for tolerance in (1e-4, 1e-6):
        result = _run(coupled, f"simulation.step_control.tolerance={tolerance}")
        assert result.status == "completed" and result.info["engine"] == "interpreted"
        assert np.array_equal(result.time, fixed.time)  # the output grid
        errors.append(np.max(np.abs(result["plant.y"] - native["plant.y"][::100])))
        steps.append(result.info["step_control"]["accepted"])
    held = np.max(np.abs(fixed["plant.y"] - native["plant.y"][::100]))
    # measured: held 6.1e-3; 1e-4: 3.0e-3 in 200 steps (the output interval's, as two halves);
    # 1e-6: 7.0e-4 in 758 accepted steps (341 rejected), as a fixed step of 1 ms in 2,000
    assert errors[1] < errors[0] / 3 and errors[0] < held, (errors, held)
    assert steps[1] > 3 * steps[0] >= 3 * 200, steps


def test_a_rejected_step_leaves_no_trace(plant_fmu, monkeypatch):
    """Every step first tried at odd sizes and thrown away (the master's restore, as a rejection):
    the run is the same, bit for bit, as without them."""
    coupled = LOOP.replace("PLANT", f"{{type: fmu, path: {plant_fmu}, direct_feedthrough: false}}")
    settings = ("simulation.step_control.tolerance=1e-6", "simulation.t_end=1.0")
    clean = _run(coupled, *settings)
    step = step_control._step

    def with_trials(master, t, h):
        saved = master._snapshot(0)
        step(master, t, 0.37 * h)
        step(master, t + 0.37 * h, 0.41 * h)
        master._restore(saved)
        step(master, t, h)

    monkeypatch.setattr(step_control, "_step", with_trials)
    tried = _run(coupled, *settings)
    assert clean.status == tried.status == "completed" and clean.info["step_control"]["rejected"] > 0
    assert np.array_equal(clean.data, tried.data) and np.array_equal(clean.time, tried.time)


def test_run_json_records_the_accepted_and_rejected_steps(plant_fmu, tmp_path, capsys):
    path = tmp_path / "coupled.yaml"
    path.write_text(LOOP.replace("PLANT", f"{{type: fmu, path: {plant_fmu}, direct_feedthrough: false}}"))
    assert main(["run", str(path), "--out", str(tmp_path / "out"), "--set", "simulation.step_control.tolerance=1e-6",
                 "--set", "simulation.t_end=1.0"]) == 0
    recorded = json.loads((tmp_path / "out" / "run.json").read_text())["step_control"]
    assert recorded["accepted"] > 100 and recorded["rejected"] >= 1 and recorded["tolerance"] == 1e-6
    assert 0 < recorded["smallest_step"] <= recorded["largest_step"] <= 0.01


def test_an_fmu_that_cannot_save_its_state_forces_fixed_steps_and_is_named(plant_fmu, tmp_path):
    frozen = tmp_path / "frozen.fmu"
    with zipfile.ZipFile(plant_fmu) as source, zipfile.ZipFile(frozen, "w") as target:
        for item in source.infolist():
            data = source.read(item)
            if item.filename == "modelDescription.xml":
                data = data.replace(b'canSerializeFMUstate="true"', b'canSerializeFMUstate="false"')
            target.writestr(item, data)
    coupled = LOOP.replace("PLANT", f"{{type: fmu, path: {frozen}, direct_feedthrough: false}}")
    result = _run(coupled, "simulation.step_control.tolerance=1e-5")
    fixed = _run(coupled)
    assert result.status == "completed" and np.array_equal(result.data, fixed.data)
    assert "FMU block(s) plant cannot save their state" in result.info["step_control"]["off"]


def test_what_step_control_cannot_run_is_refused_with_the_reason(plant_fmu):
    coupled = LOOP.replace("PLANT", f"{{type: fmu, path: {plant_fmu}}}")
    with cosim.load_text(coupled, overrides=["simulation.step_control.tolerance=1e-5"]) as diagram:
        with pytest.raises(CosimError, match="runs on the interpreted master"):
            diagram.simulate(engine="hybrid")
    sampled = LOOP.replace("PLANT", f"{{type: fmu, path: {plant_fmu}}}").replace(
        "{type: Gain, params: {k: 20.0}}", "{type: Gain, sample_time: 0.01, params: {k: 20.0}}")
    with pytest.raises(CosimError, match="block 'feedback' runs sampled"):
        _run(sampled, "simulation.step_control.tolerance=1e-5")
    with pytest.raises(CosimError, match="input_extrapolation: not combined yet"):
        cosim.load_text(coupled, overrides=["simulation.step_control.tolerance=1e-5",
                                            "simulation.input_extrapolation=1"])
    with pytest.raises(CosimError, match="min_step .* <= max_step .* <= step"):
        cosim.load_text(coupled, overrides=["simulation.step_control.max_step=0.1"])
