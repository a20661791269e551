"""FMUs as blocks: co-simulation and model exchange, FMI 2.0 and 3.0, ports, events, life cycle."""

from __future__ import annotations

import numpy as np
import pytest

import cosim
from cosim.cli import main
from fmu.importing.block import set_fmu_logging

MSD_NATIVE = "native: {type: StateSpace, params: {A: [[0, 1], [-40, -0.4]], B: [[0], [1]], C: [[1, 0]], x0: [0.1, 0]}}"


def test_a_model_exchange_fmu_integrated_by_the_master_matches_the_native_block(fmus, fmu_diagram):
    for key in ("msd", "msd3"):
        path = fmu_diagram(f"""
diagram: me
blocks:
  plant: {{type: fmu, path: {fmus[key]}, interface: me}}
  {MSD_NATIVE}
  force: {{type: Sine, params: {{amplitude: 2.0, frequency_hz: 0.7}}}}
connections: [[force.y, plant.F], [force.y, native.u]]
simulation: {{t_end: 10.0, step: 0.001}}
""")
        result = cosim.run(path)
        assert result.status == "completed"
        assert np.max(np.abs(result["plant.position"] - result["native.y"])) <= 1e-8
        assert np.ptp(result["native.y"]) > 0.1


def test_a_co_simulation_fmu_in_closed_loop_matches_the_same_loop_of_native_blocks(fmus, fmu_diagram):
    """The loop: u = 50 (r - x) - 5 v, held over each communication step (a CS FMU holds its
    inputs; the native plant gets the same hold from a ZeroOrderHold)."""
    loop = """
  reference: {type: Step, params: {t_step: 0.5, final: 0.2}}
  error: {type: Sum, params: {signs: "+-"}}
  kp: {type: Gain, params: {k: 50.0}}
  kd: {type: Gain, params: {k: 5.0}}
  control: {type: Sum, params: {signs: "+-"}}
"""
    path = fmu_diagram(f"""
diagram: cs_loop
blocks:
  plant: {{type: fmu, path: {fmus["msd"]}, params: {{solver_step: 0.001}}}}
  {MSD_NATIVE.replace("C: [[1, 0]]", "C: [[1, 0], [0, 1]]")}
  hold: {{type: ZeroOrderHold, params: {{period: 0.001}}}}
{loop}{loop.replace(": {type", "_n: {type")}
connections:
  - [reference.y, error.u1]
  - [plant.position, error.u2]
  - [error.y, kp.u]
  - [plant.velocity, kd.u]
  - [kp.y, control.u1]
  - [kd.y, control.u2]
  - [control.y, plant.F]
  - [reference_n.y, error_n.u1]
  - ["native.y[0]", error_n.u2]
  - [error_n.y, kp_n.u]
  - ["native.y[1]", kd_n.u]
  - [kp_n.y, control_n.u1]
  - [kd_n.y, control_n.u2]
  - [control_n.y, hold.u]
  - [hold.y, native.u]
simulation: {{t_end: 3.0, step: 0.001}}
""")
    with cosim.load(path) as diagram:
        assert diagram.blocks["plant"].kind == "cs"
        result = diagram.simulate()
    x_fmu, x_native = result["plant.position"], result["native.y"][:, 0]
    assert np.max(np.abs(x_fmu - x_native)) <= 1e-10
    assert abs(x_fmu[-1] - 0.2 * 50 / 90) < 5e-3  # settles to r kp / (k + kp)


def test_a_python_fmu_built_by_pythonfmu_runs_as_a_block(tmp_path, fmu_diagram):
    import pythonfmu.builder as builder
    script = tmp_path / "pylag.py"
    script.write_text('''
from pythonfmu import Fmi2Causality, Fmi2Slave, Real


class PyLag(Fmi2Slave):
    """x' = (u - x) / tau by 10 explicit Euler sub-steps per doStep."""

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.tau, self.u, self.y = 0.5, 0.0, 0.0
        self.register_variable(Real("tau", causality=Fmi2Causality.parameter, variability="fixed"))
        self.register_variable(Real("u", causality=Fmi2Causality.input))
        self.register_variable(Real("y", causality=Fmi2Causality.output))

    def do_step(self, current_time, step_size):
        for _ in range(10):
            self.y += step_size / 10 * (self.u - self.y) / self.tau
        return True
''')
    fmu = builder.FmuBuilder.build_FMU(script, dest=tmp_path)
    result = cosim.run(fmu_diagram(f"""
diagram: py
blocks:
  lag: {{type: fmu, path: {fmu}, params: {{tau: 0.25}}}}
  one: {{type: Constant, params: {{value: 1.0}}}}
connections: [[one.y, lag.u]]
simulation: {{t_end: 1.0, step: 0.01}}
"""))
    k = np.arange(len(result.time))
    assert result["lag.y"] == pytest.approx(1.0 - (1.0 - 0.001 / 0.25) ** (10 * k), rel=1e-12)


def test_direct_feedthrough_of_an_fmu_is_ordered_between_native_blocks(fmus, fmu_diagram):
    path = fmu_diagram(f"""
diagram: order
blocks:
  scale: {{type: Gain, params: {{k: 10.0}}}}
  lag: {{type: fmu, path: {fmus["lag"]}, interface: cs, params: {{k: 2.0}}}}
  wave: {{type: Sine, params: {{frequency_hz: 1.0}}}}
connections: [[wave.y, lag.u], [lag.y, scale.u]]
simulation: {{t_end: 1.0, step: 0.01}}
""")
    with cosim.load(path) as diagram:
        assert diagram.order.index("wave") < diagram.order.index("lag") < diagram.order.index("scale")
        assert diagram.blocks["lag"].feedthrough() == {"y": ("u",)}
        result = diagram.simulate()
    wave, y = result["wave.y"], result["lag.y"]
    assert y[0] == pytest.approx(2.0 * wave[0]) and y[25] != pytest.approx(2.0 * wave[24])
    x = y - 2.0 * wave  # the state part, without the same-instant feedthrough
    assert np.all(np.abs(np.diff(x)) < 0.011)  # x is smooth: the feedthrough was not delayed
    assert np.array_equal(result["scale.y"], 10.0 * y)


def test_a_loop_through_fmu_feedthrough_is_solved_and_with_loop_solver_none_refused(fmus, fmu_diagram):
    """u = 1 - 0.5 y, y = 2 u + x, x' = -x + u: y = 1 + 0.2 (1 - exp(-1.25 t))."""
    text = f"""
diagram: loop
blocks:
  one: {{type: Constant, params: {{value: 1.0}}}}
  error: {{type: Sum, params: {{signs: "+-"}}}}
  lag: {{type: fmu, path: {fmus["lag"]}, interface: me}}
  back: {{type: Gain, params: {{k: 0.5}}}}
connections: [[one.y, error.u1], [back.y, error.u2], [error.y, lag.u], [lag.y, back.u]]
simulation: {{t_end: 2.0, step: 0.01}}
"""
    with cosim.load(fmu_diagram(text)) as diagram:
        result = diagram.simulate()
    assert result.status == "completed"
    expected = 1.0 + 0.2 * (1.0 - np.exp(-1.25 * result.time))
    assert np.max(np.abs(result["lag.y"].ravel() - expected)) <= 1e-9
    with pytest.raises(cosim.DiagramError, match=r"algebraic loop: .*lag.y -> back.u -> back.y -> error.u2"):
        cosim.load(fmu_diagram(text.replace("step: 0.01}", "step: 0.01, loop_solver: none}")))


def test_integer_and_boolean_ports_follow_the_documented_conversion(fmus, fmu_diagram):
    path = fmu_diagram(f"""
diagram: types
blocks:
  tick: {{type: fmu, path: {fmus["ticker"]}, interface: me, params: {{period: 0.1, start_count: 3}}}}
  w: {{type: Constant, params: {{value: [1.5, -2.0]}}}}
  gain: {{type: Constant, params: {{value: -2.5}}}}
  enable: {{type: Step, params: {{t_step: 0.25, initial: 0.0, final: 0.3}}}}
connections: [[w.y, tick.w], [gain.y, tick.gain], [enable.y, tick.enable]]
simulation: {{t_end: 1.0, step: 0.001}}
""")
    result = cosim.run(path)
    assert result["tick.y"][-1].tolist() == [-3 * 1.5, -0.5]  # gain -2.5 -> -3 (halves away from zero)
    assert result["tick.positive"][-1] == 0.0  # Boolean output as float: w[2] < 0
    count = result["tick.count"]
    t = result.time
    # enabled (0.3 is nonzero, so true) from 0.25 s: time events at 0.3, 0.4, ..., 1.0 add 8
    assert count[t < 0.3].max() == 3 and count[-1] == 3 + 8
    assert count[np.searchsorted(t, 0.3)] == 4 and count[np.searchsorted(t, 0.3) - 1] == 3


def test_fmi3_arrays_form_vector_ports_in_both_interfaces(fmus, fmu_diagram):
    path = fmu_diagram(f"""
diagram: arrays
blocks:
  me: {{type: fmu, path: {fmus["array3"]}, interface: me, params: {{k: 2.0}}}}
  cs: {{type: fmu, path: {fmus["array3"]}, interface: cs}}
  u: {{type: Constant, params: {{value: [1.0, -4.0]}}}}
connections: [[u.y, me.u], [u.y, cs.u]]
simulation: {{t_end: 1.0, step: 0.001}}
""")
    with cosim.load(path) as diagram:
        ports = {p.name: (p.size, p.unit) for p in diagram.blocks["me"].input_ports()}
        assert ports == {"u": (2, "N"), "on": (1, None)}
        result = diagram.simulate()
    assert result["me.y"][-1].tolist() == [2.0, -8.0] and result["cs.y"][-1].tolist() == [3.0, -12.0]
    assert result["me.x"][-1] == pytest.approx(1 - np.exp(-1.0), abs=1e-12)
    assert result["cs.count"][-1] == 7.0


def test_the_same_fmu_twice_is_two_instances(fmus, fmu_diagram):
    path = fmu_diagram(f"""
diagram: twice
blocks:
  soft: {{type: fmu, path: {fmus["msd"]}, interface: me, params: {{k: 10.0}}}}
  stiff: {{type: fmu, path: {fmus["msd"]}, interface: me, params: {{k: 90.0}}}}
simulation: {{t_end: 2.0, step: 0.001}}
""")
    with cosim.load(path) as diagram:
        folders = {diagram.blocks[n].archive.folder for n in ("soft", "stiff")}
        assert len(folders) == 2
        result = diagram.simulate()
    omega = lambda k: np.sqrt(k - 0.04)  # noqa: E731  (damped natural frequency, m = 1, d = 0.4)
    for name, k in (("soft", 10.0), ("stiff", 90.0)):
        x = result[f"{name}.position"]
        expected = 0.1 * np.exp(-0.2 * result.time) * (np.cos(omega(k) * result.time)
                                                        + 0.2 / omega(k) * np.sin(omega(k) * result.time))
        assert np.max(np.abs(x - expected)) < 1e-8


def test_extracted_files_are_removed_after_the_run(fmus, fmu_diagram):
    path = fmu_diagram(f"""
diagram: clean
blocks:
  plant: {{type: fmu, path: {fmus["msd"]}}}
simulation: {{t_end: 0.01, step: 0.001}}
""")
    diagram = cosim.load(path)
    folder = diagram.blocks["plant"].archive.folder
    assert (folder / "modelDescription.xml").exists()
    diagram.simulate()
    diagram.simulate()  # a second run re-instantiates
    diagram.close()
    assert not folder.exists()


def test_cosim_inspect_prints_the_interface(fmus, capsys):
    assert main(["inspect", str(fmus["ticker"])]) == 0
    text = capsys.readouterr().out
    assert "Ticker: FMI 2.0; co-simulation, model exchange; platforms: linux64" in text
    assert "inputs: w(2), gain(1), enable(1)" in text
    assert "direct feedthrough: y <- w, gain; positive <- w" in text
    assert "param  period: Real [s], start 0.1" in text


def test_fmu_log_reaches_our_log(fmus, fmu_diagram, capsys):
    path = fmu_diagram(f"""
diagram: fails
blocks:
  bad: {{type: fmu, path: {fmus["failing"]}}}
simulation: {{t_end: 1.0, step: 0.01}}
""")
    try:
        assert main(["--fmu-log", "run", path, "--out", path + ".out"]) == 1
    finally:
        set_fmu_logging(False)
    err = capsys.readouterr().err
    assert "fmu: [ERROR] bad: internal solver diverged at t = 0.5" in err
