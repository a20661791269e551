"""Sampled blocks exported as co-simulation FMUs that run at their period (fmu.exporting.sampled):
the digital controller of the paper, a sampled PI law behind its zero-order hold, a unit delay;
run by our master beside native blocks, by FMPy's co-simulation, and as an SSP by our master,
libcosim and OMSimulator."""

from __future__ import annotations

import os
import subprocess
import zipfile

import fmpy
import numpy as np
import pytest
import yaml
from fmpy.validation import validate_fmu

import cosim
from cosim.cli import main
from cosim.ssp.archive import SspError
from cosim.ssp.exporting import export_ssp
from fmu.exporting.export import ExportError, export_fmu
from fmu.importing.archive import ZippedFmu
from fmu.importing.interface import read_interface
from tests.conftest import DIAGRAMS
from tests.cosim.ssp.test_round_trip import libcosim_plant_c

PAPER = DIAGRAMS / "gierlak2019.yaml"
SAMPLED = ["controller.sample_time=0.001", "simulation.t_end=3"]
PI = DIAGRAMS / "sampled_pi_motor.yaml"


def _replace(diagram_file, tmp_path, name: str, fmu, drop=(), rewire=None, overrides=()) -> cosim.Diagram:
    """The diagram with blocks ``drop`` gone and ``name`` the FMU (connections renamed by ``rewire``)."""
    text = yaml.safe_load(diagram_file.read_text())
    for block in drop:
        del text["blocks"][block]
    text["blocks"][name] = {"type": "fmu", "path": str(fmu)}
    text.pop("figures", None)
    rewire = rewire or {}
    text["connections"] = [[rewire.get(a, a), rewire.get(b, b)] for a, b in text["connections"]
                           if rewire.get(a, a) and rewire.get(b, b)]
    path = tmp_path / f"{diagram_file.stem}_{name}_fmu.yaml"
    path.write_text(yaml.safe_dump(text))
    return cosim.load(path, list(overrides))


@pytest.fixture(scope="module")
def paper_sampled():
    """The paper with its controller sampled at 1 ms, run natively (compiled engine)."""
    with cosim.load(PAPER, SAMPLED) as diagram:
        return diagram.simulate()


@pytest.fixture(scope="module", params=["2", "3"])
def controller_fmu(request, tmp_path_factory):
    """``cosim export-fmu diagrams/gierlak2019.yaml --blocks controller --set controller.sample_time=0.001``."""
    out = tmp_path_factory.mktemp("sampled") / f"controller{request.param}.fmu"
    assert main(["export-fmu", str(PAPER), "--blocks", "controller", "--set", "controller.sample_time=0.001",
                 "--fmi", request.param, "-o", str(out)]) == 0
    return out


def test_the_sampled_controller_exports_as_a_co_simulation_fmu_that_says_its_period(controller_fmu):
    assert validate_fmu(str(controller_fmu)) == []
    description = fmpy.read_model_description(str(controller_fmu))
    assert description.coSimulation is not None and description.modelExchange is None
    assert description.defaultExperiment.stepSize == "0.001"
    interface = read_interface(ZippedFmu(controller_fmu))
    assert interface.sample_period == 0.001 and interface.n_states == 0
    # the torque reads the contact force at the hit: declared, so importers order the loop
    assert "lam" in interface.feedthrough["u"]
    outputs = [v for v in description.modelVariables if v.causality == "output"]
    assert outputs and all(v.variability == "discrete" for v in outputs)


def test_the_sampled_controller_fmu_with_the_native_plant_is_the_native_sampled_run(controller_fmu, paper_sampled,
                                                                                      tmp_path):
    # the FMU says its period, so `type: fmu` runs it sampled without a sample_time: (measured 6.6e-14 m)
    with _replace(PAPER, tmp_path, "controller", controller_fmu, overrides=["simulation.t_end=3"]) as diagram:
        assert diagram.blocks["controller"].sample_time.period == 0.001
        ours = diagram.simulate()
    assert ours.status == "completed" and ours.time[-1] == pytest.approx(3.0)
    assert np.max(np.abs(ours["arm.c"] - paper_sampled["arm.c"])) < 1e-12
    assert np.max(np.abs(ours["surface.F_n"] - paper_sampled["surface.F_n"])) < 1e-9
    assert np.ptp(paper_sampled["arm.c"][:, 0]) > 1e-4  # it slid


def _reference_cases() -> list[tuple[float, float]]:
    """Reference steps (t_step [s], final [rad/s]): a grid with zero, off-grid times and the
    corners, and seeded random draws."""
    grid = [(t, f) for t in (0.0, 0.105, 2.995) for f in (0.0, 1.0, -3.7)]
    rng = np.random.default_rng(28)
    return grid + [(round(float(t), 4), float(f)) for t, f in zip(rng.uniform(0, 3, 4), rng.uniform(-5, 5, 4))]


@pytest.fixture(scope="module")
def pi_fmu(tmp_path_factory):
    """The zero-order hold and the PI law run every 10 ms (forward Euler), one FMU."""
    out = tmp_path_factory.mktemp("pi") / "pi.fmu"
    with cosim.load(PI) as diagram:
        export_fmu(diagram, ["sampler", "controller"], out)
    return out


def test_a_hold_and_a_sampled_pi_law_as_one_fmu_drive_the_motor_as_the_native_blocks(pi_fmu, tmp_path):
    cases = _reference_cases()
    passed = 0
    for t_step, final in cases:
        overrides = [f"reference.t_step={t_step}", f"reference.final={final}"]
        rewire = {"sampler.u": "pi.u", "error.y": "error.y", "sampler.y": None, "controller.u": None,
                  "controller.y": "pi.controller_y"}
        with _replace(PI, tmp_path, "pi", pi_fmu, drop=("sampler", "controller"), rewire=rewire,
                      overrides=overrides) as diagram:
            ours = diagram.simulate()
        with cosim.load(PI, overrides) as native_diagram:
            native = native_diagram.simulate()
        assert ours.status == native.status == "completed"
        same = np.max(np.abs(ours["motor.y"] - native["motor.y"])) <= 1e-12 and \
            np.max(np.abs(ours["pi.controller_y"] - native["controller.y"])) <= 1e-12
        passed += bool(same)
    assert passed == len(cases) == 13


SAMPLED_LOOP = """
diagram: sampled_loop
blocks:
  reference: {type: Constant, params: {value: 1.0}}
  error: {type: Sum, params: {signs: "+-"}}
  pi: PI
  feedback: {type: Gain, params: {k: 0.5}}
connections:
  - [reference.y, error.u1]
  - [error.y, pi.u]
  - [pi.y, feedback.u]
  - [feedback.y, error.u2]
simulation: {t_end: 1.0, step: 0.01}
"""


def test_a_sampled_fmu_in_a_loop_steps_from_the_inputs_it_sampled_as_the_native_block(tmp_path):
    # the loop error -> pi -> feedback -> error is broken at the sampled PI: at a hit it samples the
    # error, its new output acts, the error is evaluated again; its state must step from the sample
    # (stepping from the error evaluated after it: 7.3 off at k = 0.5)
    native_pi = "{type: TransferFunction, sample_time: 0.01, params: {num: [2.0, 8.0], den: [1.0, 0.0]}}"
    with cosim.load_text(SAMPLED_LOOP.replace("PI", native_pi)) as diagram:
        fmu = export_fmu(diagram, ["pi"], tmp_path / "pi.fmu")
    gains = (0.0, 0.5, -0.8, 1.5)
    equal = 0
    for k in gains:
        gain = [f"feedback.k={k}"]
        with cosim.load_text(SAMPLED_LOOP.replace("PI", native_pi), overrides=gain) as diagram:
            native = diagram.simulate()
        with cosim.load_text(SAMPLED_LOOP.replace("PI", f"{{type: fmu, path: {fmu}}}"), overrides=gain) as diagram:
            ours = diagram.simulate()
        assert ours.status == native.status == "completed"
        equal += bool(np.array_equal(ours["pi.y"], native["pi.y"]) and np.ptp(native["pi.y"]) > 0.1)
    assert equal == len(gains)


UNIT_DELAY = """
diagram: delay
blocks:
  wave: {type: Sine, params: {frequency_hz: 1.0}}
  delay: {type: UnitDelay, params: {period: 0.01, x0: [0.5]}}
connections: [[wave.y, delay.u]]
simulation: {t_end: 1.0, step: 0.01}
"""


@pytest.mark.parametrize("version", [2, 3])
def test_a_unit_delay_fmu_under_fmpys_co_simulation_gives_the_input_of_the_previous_sample(tmp_path, version):
    with cosim.load_text(UNIT_DELAY) as diagram:
        out = export_fmu(diagram, ["delay"], tmp_path / f"delay{version}.fmu", fmi_version=version)
        native = diagram.simulate()
    assert validate_fmu(str(out)) == []
    t = np.arange(101) * 0.01
    wave = np.sin(2 * np.pi * t)
    signal = np.array(list(zip(t, wave)), dtype=[("time", float), ("u", float)])
    theirs = fmpy.simulate_fmu(str(out), stop_time=1.0, output_interval=0.01, input=signal, output=["y"])
    # FMPy sets u(t_k), steps, reads y at t_k+1: the sample of t_k, a hit's state, 0.5 before the first
    assert theirs["y"][0] == 0.5
    assert np.allclose(theirs["y"][1:], wave[:-1], rtol=0, atol=1e-12)
    assert np.allclose(native["delay.y"], np.concatenate([[0.5], wave[:-1]]), rtol=0, atol=1e-12)


def test_model_exchange_mixed_selections_and_two_periods_are_refused_with_the_reason(tmp_path):
    with cosim.load(PAPER, ["controller.sample_time=0.001"]) as diagram:
        with pytest.raises(ExportError, match="co-simulation only"):
            export_fmu(diagram, ["controller"], tmp_path / "me.fmu", interfaces=("me",))
        with pytest.raises(ExportError, match="run sampled and arm do not"):
            export_fmu(diagram, ["controller", "arm"], tmp_path / "mixed.fmu")
    with cosim.load(PI, ["sampler.period=0.02"]) as diagram:
        with pytest.raises(ExportError, match="different periods"):
            export_fmu(diagram, ["sampler", "controller"], tmp_path / "two.fmu")
    with cosim.load(PAPER, ["controller.sample_time=0.001"]) as diagram:
        with pytest.raises(SspError, match="implementation cs"):
            export_ssp(diagram, tmp_path / "me.ssp", groups={"plant": ["arm", "surface"]}, implementation="me")


@pytest.fixture(scope="module")
def sampled_ssp(tmp_path_factory):
    """``cosim export-ssp diagrams/gierlak2019.yaml --group plant=arm,surface --set
    controller.sample_time=0.001``: co-simulation components (the controller can be nothing else)."""
    out = tmp_path_factory.mktemp("sampled_ssp") / "sampled.ssp"
    assert main(["export-ssp", str(PAPER), "--group", "plant=arm,surface", "-o", str(out),
                 *(f"--set={s}" for s in SAMPLED)]) == 0
    return out


BLOCKS = ("plant", "motion", "force", "controller", "desired_depth")


def test_the_sampled_paper_as_an_ssp_of_fmus_runs_here_as_the_native_sampled_diagram(sampled_ssp, paper_sampled,
                                                                                     tmp_path):
    # the contact force the controller samples feeds through from its torque: the plant FMU
    # latches it (co-simulation only), the value at the hit under the torque held over the step
    with zipfile.ZipFile(sampled_ssp) as archive:
        (tmp_path / "plant.fmu").write_bytes(archive.read("resources/plant.fmu"))
    assert validate_fmu(str(tmp_path / "plant.fmu")) == []
    plant = fmpy.read_model_description(str(tmp_path / "plant.fmu"))
    assert plant.modelExchange is None
    assert [o.variable.name for o in plant.outputs if "latched" in o.variable.description] == ["lam[1]"]
    assert [o.dependencies for o in plant.outputs if o.variable.name == "lam[1]"] == [[]]
    # the plant stepped under the torque the sampled controller holds: no coupling error left when
    # the FMUs keep their feedthrough (measured 1.7e-14 m over 3 s)
    with cosim.load(sampled_ssp, [f"{b}.direct_feedthrough=true" for b in BLOCKS]) as diagram:
        assert diagram.blocks["controller"].sample_time.period == 0.001
        ours = diagram.simulate()
    assert ours.status == "completed"
    assert np.max(np.abs(ours["plant.c"] - paper_sampled["arm.c"])) < 1e-12


def test_libcosim_runs_the_sampled_ssp_for_3_s_as_our_jacobi_run(sampled_ssp):
    c = libcosim_plant_c(sampled_ssp, 3000)
    with cosim.load(sampled_ssp) as diagram:  # the import's default: libcosim's Jacobi stepping
        ours = diagram.simulate()
    with cosim.load(sampled_ssp, ["simulation.initialization=start_values"]) as diagram:
        from_start_values = diagram.simulate()
    assert ours.status == from_start_values.status == "completed"
    assert ours.info["initialization"]["propagated_into"] == list(BLOCKS)
    error, before = (np.max(np.abs(c - run["plant.c"][1:])) for run in (ours, from_start_values))
    print(f"libcosim - ours over 3 s: {error:.2g} m ({before:.2g} m from start values)")
    # both propagate the initial outputs into the connected inputs in Initialization Mode before the
    # first step (ours: cosim.engines.start_point, 3 passes), so the controller's first torque is the
    # same: measured 6.9e-14 m over 3 s, bit for bit to 1 s (the plant's events, located inside doStep,
    # move in their last bits with libcosim's integer-nanosecond times: 3.3e-16 m with
    # arm.zero_crossings=false surface.zero_crossings=false); each FMU from its inputs' start values
    # (simulation.initialization=start_values, before issue #28): 3.2e-7 m
    assert error < 1e-9 and before > 1e-7
    assert np.ptp(ours["plant.c"][:, 0]) > 1e-4


def _omsimulator_against_ours(ssp, tmp_path) -> float:
    """max |c_OMSimulator - c_ours| [m] over the SSP's 3 s (``OMSimulator ssp --stopTime=3``; ours
    with the components' feedthrough kept), both runs checked to have completed."""
    from tests.cosim.ssp.test_omsimulator import _at, _read, _theirs

    with cosim.load(ssp, [f"{b}.direct_feedthrough=true" for b in BLOCKS]) as diagram:
        ours = diagram.simulate()
    result = tmp_path / "oms.csv"
    done = subprocess.run([os.environ["OMSIMULATOR"], str(ssp), "--stopTime=3", f"--resultFile={result}"],
                          capture_output=True, text=True, cwd=tmp_path, timeout=600)
    assert done.returncode == 0 and "error" not in done.stdout.lower(), done.stdout[-2000:]
    times, theirs = _read(result)
    assert times[-1] == pytest.approx(3.0) and ours.status == "completed", ours.message
    return max(np.max(np.abs(_at(times, _theirs(theirs, f"plant.c[{i}]"), ours.time) - ours["plant.c"][:, i]))
               for i in (0, 1))


@pytest.mark.skipif(not os.environ.get("OMSIMULATOR"), reason="OMSIMULATOR=path/to/OMSimulator is not set")
def test_omsimulator_runs_the_sampled_ssp_for_3_s_as_here(sampled_ssp, tmp_path):
    """The contact force the sampled controller reads feeds through from its torque: the plant
    FMU latches it (fmu.exporting.latched), so OMSimulator's weakly coupled master finds no loop
    plant.lam -> controller -> plant.u to solve and passes what ours does: measured 5.1e-13 m over
    3 s (solving the loop with KINSOL, as before: 3.2e-10 m over 0.5 s, then flag -7 in the stuck
    phase from 1.706 s, where the loop is singular, 9e-3 m by 2 s; the guard stopped it at 2.996 s)."""
    error = _omsimulator_against_ours(sampled_ssp, tmp_path)
    print(f"OMSimulator - ours over 3 s: {error:.2g} m")
    assert error < 1e-9


def _sweep_cases() -> list:
    """(sample period s, Ke N/m, mu, controller seed): the corners of periods 1 and 10 ms by
    (Ke, mu) = (800, 0) (frictionless: the end point never sticks) and (2000, 0.08), and 3 seeded
    random draws over periods 1..10 ms, Ke 800..2000, mu 0..0.08, seeds 0..19."""
    corners = [(period, ke, mu, 0) for period in (0.001, 0.01) for ke, mu in ((800.0, 0.0), (2000.0, 0.08))]
    rng = np.random.default_rng(28)
    draws = [(float(rng.choice([0.001, 0.002, 0.004, 0.005, 0.01])), float(np.round(rng.uniform(800, 2000))),
              float(np.round(rng.uniform(0.0, 0.08), 3)), int(rng.integers(20))) for _ in range(3)]
    # the third draw: our master parts from the native run (and OMSimulator, which agrees with it) at
    # 2.025 s, where a joint's mode follows the sign of a rounding residue (test_export_sampled_stuck.py)
    draws[2] = pytest.param(*draws[2], marks=pytest.mark.xfail(strict=True, reason="a joint's mode on a rounding "
                                                                                   "residue: 2.9e-7 m from 2.025 s"))
    return corners + draws


@pytest.mark.skipif(not os.environ.get("OMSIMULATOR"), reason="OMSIMULATOR=path/to/OMSimulator is not set")
@pytest.mark.parametrize("period, ke, mu, seed", _sweep_cases())
def test_omsimulator_runs_the_sampled_ssp_as_here_across_periods_surfaces_and_draws(tmp_path, period, ke, mu, seed):
    """The exchange above is not one lucky point: each case exported and run 3 s in OMSimulator
    and here (measured on 740d781: 6 of 7 within 1e-9 m, c 5.0e-13 to 5.1e-13 m; the third draw 2.9e-7 m,
    there ours is the run that parts from the native one; 7 of 7 on 4344e5b, before the stick-loop merge)."""
    ssp = tmp_path / "sampled.ssp"
    settings = [f"controller.sample_time={period}", f"surface.Ke={ke}", f"surface.mu={mu}",
                f"controller.seed={seed}", "simulation.t_end=3"]
    assert main(["export-ssp", str(PAPER), "--group", "plant=arm,surface", "-o", str(ssp),
                 *(f"--set={s}" for s in settings)]) == 0
    error = _omsimulator_against_ours(ssp, tmp_path)
    print(f"period {period} Ke {ke} mu {mu} seed {seed}: OMSimulator - ours over 3 s {error:.2g} m")
    assert error < 1e-9
