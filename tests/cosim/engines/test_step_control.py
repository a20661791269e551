"""An error-controlled communication step (``simulation.step_control``, cosim.engines.step_control):
step doubling on the coupling signals, rejected steps repeated from the saved state."""

from __future__ import annotations

import json
import signal

import numpy as np
import pytest

import cosim
import cosim.engines.step_control as step_control
from cosim.cli import main
from cosim.engines.choose import generated_model
from cosim.engines.compiled_steps import CompiledSteps
from cosim.engines.interpreted import Master
from cosim.errors import CosimError
from tests.cosim.engines.conftest import LOOP, NATIVE, with_capability_off


def _run(text: str, *overrides: str) -> cosim.Result:
    with cosim.load_text(text, overrides=list(overrides)) as diagram:
        return diagram.simulate()


def _on_the_python_master(text: str, *overrides: str) -> cosim.Result:
    """The run with its macro steps on the Python master around the compiled kernel (auto takes
    them in compiled code, the same bits: tests/cosim/engines/test_compiled_steps.py)."""
    with cosim.load_text(text, overrides=list(overrides)) as diagram:
        return Master(diagram, diagram.simulation, kernel=generated_model(diagram, "hybrid")).run()


def test_a_tighter_tolerance_takes_more_steps_and_comes_closer_to_the_native_loop(plant_fmu):
    native = _run(LOOP.replace("PLANT", NATIVE), "simulation.step=0.0001")
    coupled = LOOP.replace("PLANT", f"{{type: fmu, path: {plant_fmu}, direct_feedthrough: false}}")
    fixed = _run(coupled)
    errors, steps = [], []
    for tolerance in (1e-4, 1e-6):
        result = _run(coupled, f"simulation.step_control.tolerance={tolerance}")
        assert result.status == "completed" and result.info["engine"] == "hybrid"  # (the native blocks compiled)
        assert np.array_equal(result.time, fixed.time)  # the output grid
        errors.append(np.max(np.abs(result["plant.y"] - native["plant.y"][::100])))
        steps.append(result.info["step_control"]["accepted"])
    held = np.max(np.abs(fixed["plant.y"] - native["plant.y"][::100]))
    # measured: held 6.1e-3; 1e-4: 3.0e-3 in 200 steps (the output interval's, as two halves);
    # 1e-6: 7.6e-4 in 717 accepted steps (314 rejected), as a fixed step of 1 ms in 2,000
    assert errors[1] < errors[0] / 3 and errors[0] < held, (errors, held)
    assert steps[1] > 3 * steps[0] >= 3 * 200, steps


@pytest.mark.parametrize("order", [0, 2])
@pytest.mark.parametrize("compiled", [False, True], ids=["python-master", "compiled"])
def test_a_rejected_step_leaves_no_trace(plant_fmu, monkeypatch, compiled, order):
    """Every macro step first tried at two odd sizes and thrown away (saved, stepped, restored, as a
    rejection: signals, states, the FMU's state, the kernel's arrays, the extrapolated inputs' past,
    whose points set the next rates), by the Python master's macro steps and by the compiled ones
    (cosim.engines.compiled_steps): the run is the same, bit for bit, as without them."""
    coupled = LOOP.replace("PLANT", f"{{type: fmu, path: {plant_fmu}, direct_feedthrough: false}}")
    settings = ["simulation.step_control.tolerance=1e-6", "simulation.t_end=1.0",
                f"simulation.input_extrapolation={order}"]

    def run() -> cosim.Result:
        with cosim.load_text(coupled, overrides=settings) as diagram:
            return Master(diagram, diagram.simulation, kernel=generated_model(diagram, "hybrid"),
                          compiled_steps=compiled).run()

    clean = run()
    steps = CompiledSteps if compiled else step_control._PythonSteps
    step = steps.step

    def with_trials(self, t, h):
        saved = self.save(0)
        step(self, t, 0.37 * h)
        step(self, t + 0.37 * h, 0.41 * h)
        self.restore(saved)
        self.release(saved)
        step(self, t, h)

    monkeypatch.setattr(steps, "step", with_trials)
    tried = run()
    assert clean.status == tried.status == "completed" and clean.info["step_control"]["rejected"] > 0
    assert tried.info["external_blocks_stepped_by"] == steps.stepped_by
    assert clean.info["step_control"] == tried.info["step_control"]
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
    frozen = with_capability_off(plant_fmu, tmp_path / "frozen.fmu", "canSerializeFMUstate")
    coupled = LOOP.replace("PLANT", f"{{type: fmu, path: {frozen}, direct_feedthrough: false}}")
    result = _run(coupled, "simulation.step_control.tolerance=1e-5")
    fixed = _run(coupled)
    assert result.status == "completed" and np.array_equal(result.data, fixed.data)
    assert "FMU block(s) plant cannot save their state" in result.info["step_control"]["off"]


def test_what_step_control_cannot_run_is_refused_with_the_reason(plant_fmu):
    coupled = LOOP.replace("PLANT", f"{{type: fmu, path: {plant_fmu}}}")
    with cosim.load_text(coupled, overrides=["simulation.step_control.tolerance=1e-5"]) as diagram:
        for engine in ("compiled", "python"):
            with pytest.raises(CosimError, match="cannot run diagram 'coupled'"):
                diagram.simulate(engine=engine)
    sampled = LOOP.replace("PLANT", f"{{type: fmu, path: {plant_fmu}}}").replace(
        "{type: Gain, params: {k: 20.0}}", "{type: Gain, sample_time: 0.01, params: {k: 20.0}}")
    with pytest.raises(CosimError, match="block 'feedback' runs sampled"):
        _run(sampled, "simulation.step_control.tolerance=1e-5")
    with pytest.raises(CosimError, match="min_step .* <= max_step .* <= step"):
        cosim.load_text(coupled, overrides=["simulation.step_control.max_step=0.1"])


def test_min_step_defaults_to_a_64th_of_the_output_interval_and_never_above_max_step():
    """1/64: the chattering stick phase of the paper takes about 2,400 steps at 15.6 us there, not
    48,000 at 1 us (1/1024) for the same error (docs/howto/master.md)."""
    for overrides, smallest, largest in (([], 0.01 / 64, 0.01),
                                         (["simulation.step_control.max_step=0.004"], 0.01 / 64, 0.004),
                                         (["simulation.step_control.max_step=1e-4"], 1e-4, 1e-4),
                                         (["simulation.step_control.min_step=1e-6"], 1e-6, 0.01)):
        with cosim.load_text(LOOP.replace("PLANT", NATIVE),
                             overrides=["simulation.step_control.tolerance=1e-5", *overrides]) as diagram:
            control = diagram.simulation.step_control
        assert (control.min_step, control.max_step) == (smallest, largest), overrides


def test_extrapolated_inputs_under_step_control_come_closer_in_fewer_steps(plant_fmu):
    """The unit's inputs extrapolated through the last (unevenly spaced) points: at the same
    tolerance the run is nearer the native loop than with held inputs, in fewer steps."""
    native = _run(LOOP.replace("PLANT", NATIVE), "simulation.step=0.0001")
    coupled = LOOP.replace("PLANT", f"{{type: fmu, path: {plant_fmu}, direct_feedthrough: false}}")
    runs = {order: _run(coupled, "simulation.step_control.tolerance=1e-5", f"simulation.input_extrapolation={order}")
            for order in (0, 1, 2)}
    errors = {order: np.max(np.abs(r["plant.y"] - native["plant.y"][::100])) for order, r in runs.items()}
    steps = {order: r.info["step_control"]["accepted"] for order, r in runs.items()}
    assert all(r.status == "completed" for r in runs.values())
    assert errors[1] < errors[0] / 2 and errors[2] < errors[0] / 2, errors
    assert steps[1] < steps[0] and steps[2] < steps[0], steps


def test_a_signal_whose_difference_does_not_shrink_with_the_step_is_a_jump_not_an_error():
    """Such a signal is left out of the estimate (else the step would fall to min_step at every
    contact closing or friction sticking)."""
    tolerance_units = np.array([8.0, 8.0, 0.5])  # errors / tolerance at the rejected step of 1 ms
    halved = np.array([2.0, 7.0, 0.1])  # at 0.5 ms: the first fell 4x (H^2), the second did not
    none = np.zeros(3, dtype=bool)
    jumps = step_control._discontinuous(halved, 5e-4, (1e-3, tolerance_units), none)
    assert jumps.tolist() == [False, True, False]
    assert not step_control._discontinuous(halved, 5e-4, None, none).any()  # (no retry yet: nothing to compare)
    # one that jumped stays out while it is over the tolerance (a sign term chattering) and comes back within it
    assert step_control._discontinuous(halved, 1e-3, None, jumps).tolist() == [False, True, False]
    assert not step_control._discontinuous(np.array([2.0, 0.9, 0.1]), 1e-3, None, jumps).any()


def test_steps_at_min_step_are_taken_even_where_landing_on_the_output_point_lengthens_them(plant_fmu):
    """A tolerance no step meets: every step falls to min_step and is taken there (counted), also
    the one stretched to land on the output point (0.0034 + 0.0066 s), instead of being retried
    forever."""
    coupled = LOOP.replace("PLANT", f"{{type: fmu, path: {plant_fmu}, direct_feedthrough: false}}")

    def interrupt(*args):
        raise KeyboardInterrupt

    previous = signal.signal(signal.SIGALRM, interrupt)
    signal.alarm(60)
    try:
        result = _run(coupled, "simulation.t_end=0.1", "simulation.step_control.tolerance=1e-15",
                      "simulation.step_control.min_step=0.0034")
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, previous)
    control = result.info["step_control"]
    assert result.status == "completed", result.message
    assert control["accepted"] == 20 and control["at_min_step_over_tolerance"] == 20, control


@pytest.mark.parametrize("order", [0, 2])
def test_the_hybrid_and_the_interpreted_master_take_the_same_steps_to_the_same_numbers(plant_fmu, order):
    coupled = LOOP.replace("PLANT", f"{{type: fmu, path: {plant_fmu}, direct_feedthrough: false}}")
    runs = {}
    for engine in ("interpreted", "hybrid"):
        with cosim.load_text(coupled, overrides=["simulation.step_control.tolerance=1e-6",
                                                 f"simulation.input_extrapolation={order}"]) as diagram:
            runs[engine] = diagram.simulate(engine=engine)
    interpreted, hybrid = runs["interpreted"], runs["hybrid"]
    assert hybrid.info["engine"] == "hybrid" and interpreted.info["engine"] == "interpreted"
    assert hybrid.info["step_control"] == interpreted.info["step_control"]
    assert np.max(np.abs(hybrid.data - interpreted.data)) < 1e-12


def test_a_diagram_without_co_simulation_units_runs_fixed_steps_on_every_engine_and_says_so():
    native = LOOP.replace("PLANT", NATIVE)
    runs = {}
    for engine in ("auto", "compiled", "python", "interpreted"):
        with cosim.load_text(native, overrides=["simulation.step_control.tolerance=1e-5"]) as diagram:
            runs[engine] = diagram.simulate(engine=engine)
        assert runs[engine].info["step_control"] == {"off": "fixed steps of 0.01 s: no co-simulation unit to couple"}
    with cosim.load_text(native) as diagram:
        fixed = diagram.simulate(engine="interpreted")
    for engine, result in runs.items():
        assert np.array_equal(result.data, fixed.data), engine


def test_a_step_controlled_run_shows_its_progress_over_the_output_points(plant_fmu, monkeypatch):
    class Bar:
        def __init__(self):
            self.done, self.closed = 0, False

        def update(self, n=1):
            self.done += n

        def close(self):
            self.closed = True

    bars = []

    def progress_bar(total, wanted, **_):
        bars.append((total, wanted, Bar()))
        return bars[-1][2] if wanted else None

    monkeypatch.setattr(step_control, "progress_bar", progress_bar)
    coupled = LOOP.replace("PLANT", f"{{type: fmu, path: {plant_fmu}, direct_feedthrough: false}}")
    with cosim.load_text(coupled, overrides=["simulation.step_control.tolerance=1e-5"]) as diagram:
        assert diagram.simulate(progress=True).status == "completed"
    (total, wanted, bar), = bars
    assert wanted and total == 200 and bar.done == 200 and bar.closed


def test_the_command_line_says_where_the_tolerance_was_not_met_and_when_step_control_was_off(plant_fmu, tmp_path,
                                                                                             capsys):
    path = tmp_path / "coupled.yaml"
    path.write_text(LOOP.replace("PLANT", f"{{type: fmu, path: {plant_fmu}, direct_feedthrough: false}}"))
    assert main(["run", str(path), "--out", str(tmp_path / "tight"), "--set", "simulation.t_end=0.1",
                 "--set", "simulation.step_control.tolerance=1e-15", "--set", "simulation.step_control.min_step=0.0034",
                 "-v"]) == 0
    out = capsys.readouterr().out
    assert "step control: 20 step(s) at min_step 0.0034 s over the tolerance 1e-15, the first at t = 0 s" in out
    assert "20 steps accepted" in out
    native = tmp_path / "native.yaml"
    native.write_text(LOOP.replace("PLANT", NATIVE))
    assert main(["run", str(native), "--out", str(tmp_path / "native"),
                 "--set", "simulation.step_control.tolerance=1e-6"]) == 0
    assert "step control off: fixed steps of 0.01 s: no co-simulation unit to couple" in capsys.readouterr().out
