"""Algebraic loops solved by Newton's method at every point their blocks are evaluated (issue #25):
torn where the fewest scalars break them, named by ``cosim check`` and run.json, the same numbers
on every engine, FMUs in loops, a loop without a solution stopping the run by name."""

from __future__ import annotations

import json

import numpy as np
import pytest

import cosim
from cosim.cli import main
from cosim.engines.events import EventLocator
from cosim.engines.loops import LoopSingular
from fmu.exporting.export import export_fmu

#: e = u - k e through a Gain: e = u / (1 + k); a sine and a step, so that it is solved at t_k and
#: at the stages (the integrator's state is the stage variable)
LINEAR = """
diagram: linear_loop
blocks:
  wave: {type: Sine, params: {amplitude: 2.0, frequency_hz: 0.7}}
  error: {type: Sum, params: {signs: "+-"}}
  gain: {type: Gain, params: {k: K}}
  memory: {type: Integrator}
connections:
  - [wave.y, error.u1]
  - [error.y, gain.u]
  - [gain.y, error.u2]
  - [error.y, memory.u]
simulation: {t_end: 2.0, step: 0.001}
"""


@pytest.mark.parametrize("engine", ["compiled", "python", "interpreted"])
@pytest.mark.parametrize("k", [0.5, 3.0, -0.8])
def test_a_linear_loop_of_native_blocks_matches_its_closed_form_on_every_engine(engine, k):
    result = cosim.load_text(LINEAR.replace("K", repr(k))).simulate(engine=engine)
    assert result.status == "completed"
    u = 2.0 * np.sin(2 * np.pi * 0.7 * result.time)
    assert np.max(np.abs(result["error.y"].ravel() - u / (1 + k))) <= 1e-12
    loop = result.info["loops"][0]
    assert loop["tears"] and loop["solves"] >= 2001 and loop["most_iterations"] <= 2  # linear: one step


def test_every_engine_gives_the_loop_the_same_bits():
    diagram = cosim.load_text(LINEAR.replace("K", "3.0"))
    runs = [diagram.simulate(engine=e) for e in ("compiled", "python", "interpreted")]
    assert all(np.array_equal(r.data, runs[0].data) for r in runs)
    assert runs[0].info["loops"] == runs[1].info["loops"] == runs[2].info["loops"]


def test_cosim_check_names_the_loop_and_its_tear(diagram_file, capsys):
    assert main(["check", str(diagram_file(LINEAR.replace("K", "3.0")))]) == 0
    out = capsys.readouterr().out
    assert "algebraic loop error.y -> gain.u -> gain.y -> error.u2" in out and "Newton on" in out


def test_run_json_names_the_loop_its_tear_and_its_newton_statistics(diagram_file, tmp_path):
    assert main(["run", str(diagram_file(LINEAR.replace("K", "3.0"))), "--out", str(tmp_path / "out")]) == 0
    loops = json.loads((tmp_path / "out" / "run.json").read_text())["loops"]
    assert [(row["loop"], row["tears"]) for row in loops] == [("error.y -> gain.u -> gain.y -> error.u2", ["error.y"])]
    assert loops[0]["solves"] >= 2001


def test_loop_solver_none_keeps_the_load_time_error(diagram_file):
    text = LINEAR.replace("K", "3.0").replace("step: 0.001}", "step: 0.001, loop_solver: none}")
    with pytest.raises(cosim.DiagramError, match="(?s)algebraic loop: .*loop_solver: none"):
        cosim.load(diagram_file(text))


#: y = 1 + y^2 has no real solution
NO_SOLUTION = """
diagram: no_solution
blocks:
  one: {type: Constant, params: {value: 1.0}}
  square: {type: Product}
  total: {type: Sum}
connections:
  - [one.y, total.u1]
  - [square.y, total.u2]
  - [total.y, square.u1]
  - [total.y, square.u2]
simulation: {t_end: 1.0, step: 0.01, loop_max_iterations: 30}
"""


@pytest.mark.parametrize("engine", ["compiled", "python", "interpreted"])
def test_a_loop_without_a_solution_stops_naming_the_loop_the_time_and_the_residual(engine):
    result = cosim.load_text(NO_SOLUTION).simulate(engine=engine)
    assert result.status == "failed"
    assert "algebraic loop" in result.message and "square" in result.message and "t = 0 s" in result.message
    assert "residual" in result.message and "after 30 Newton iterations" in result.message


GAIN = """
diagram: gain_fmu
blocks:
  gain: {type: Gain, params: {k: 2.0}}
  source: {type: Constant, params: {value: 0.0}}
connections: [[source.y, gain.u]]
simulation: {t_end: 1.0, step: 0.001}
"""
SUM = """
diagram: sum_fmu
blocks:
  sum: {type: Sum, params: {signs: "+-"}}
  a: {type: Constant, params: {value: 0.0}}
  b: {type: Constant, params: {value: 0.0}}
connections: [[a.y, sum.u1], [b.y, sum.u2]]
simulation: {t_end: 1.0, step: 0.001}
"""


@pytest.mark.parametrize("interface", ["me", "cs"])
def test_a_loop_of_two_feedthrough_fmus_matches_its_closed_form(tmp_path, interface):
    """Our exported Gain (k = 2) and Sum (+-) as FMUs, wired e = u - 2 e around a native sine:
    e = u / 3, the FMUs' Jacobians their directional derivatives (model exchange) or differences."""
    gain = export_fmu(cosim.load_text(GAIN), ["gain"], tmp_path / "gain.fmu")
    total = export_fmu(cosim.load_text(SUM), ["sum"], tmp_path / "sum.fmu")
    text = f"""
diagram: fmu_loop
blocks:
  wave: {{type: Sine, params: {{amplitude: 2.0, frequency_hz: 0.7}}}}
  error: {{type: fmu, path: {total}, interface: {interface}}}
  gain: {{type: fmu, path: {gain}, interface: {interface}}}
connections:
  - [wave.y, error.u1]
  - [error.y, gain.u]
  - [gain.y, error.u2]
simulation: {{t_end: 2.0, step: 0.001}}
"""
    with cosim.load_text(text) as diagram:
        result = diagram.simulate()
    assert result.status == "completed", result.message
    u = 2.0 * np.sin(2 * np.pi * 0.7 * result.time)
    assert np.max(np.abs(result["error.y"].ravel() - u / 3)) <= 1e-9
    assert result.info["loops"][0]["solves"] >= 2001


class _Switch:
    """A block with one mode that an event sets to 1 (the event iteration's view of a block)."""

    def __init__(self) -> None:
        self.modes, self.modes_changed, self.event_pending = np.zeros(1), False, False

    def on_event(self, t, x, inputs):
        self.modes_changed = self.modes[0] != 1.0
        self.modes[0] = 1.0


class _Master:
    """Stage outputs whose loop has no unique solution where the switch is in mode 1 (``singular``)."""

    def __init__(self, switch: _Switch, singular: bool) -> None:
        self.switch, self.singular, self.where, self.evaluated = switch, singular, ["", 0.0], []

    def gather(self, gathers) -> None:
        pass

    def stage_outputs(self, t: float) -> None:
        self.evaluated.append(self.switch.modes[0])
        if self.singular and self.switch.modes[0] == 1.0:
            raise LoopSingular("algebraic loop a -> b has no unique solution")


@pytest.mark.parametrize("singular", [True, False])
def test_the_event_iteration_takes_no_modes_under_which_a_loop_has_no_unique_solution(singular):
    """(A stuck end point where the controller cancels lam: its holding force is not determined.)
    The block keeps its last modes, evaluated again; the C runtime's cr_event_pass does the same
    (the controller study's cases that stopped so complete on the compiled engine:
    tests/diagrams/test_controller_study.py)."""
    switch = _Switch()
    master = _Master(switch, singular)
    locator = EventLocator(master, [("switch", switch, np.zeros(0), np.zeros(0), (), ())], 1e-10)
    locator.handle(1.0, "switch", "indicator 0")
    assert switch.modes.tolist() == ([0.0] if singular else [1.0])
    assert master.evaluated[-1] == switch.modes[0]  # the stage outputs are those of the modes kept
    assert [row[3:] for row in locator.log] == ([((0.0,), (0.0,))] if singular else [((0.0,), (1.0,))])
