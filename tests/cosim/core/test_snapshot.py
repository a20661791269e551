"""Whole-simulation snapshots: a run split at a communication point and continued gives the
uninterrupted run bit for bit, on every engine, with FMUs, in this process and in a new one; a
state refuses a diagram, a step or an engine it does not fit."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import cosim
from cosim.cli import main
from cosim.core.snapshot import SimulationState, StateError
from cosim.engines.interpreted import Master
from cosim.sweeps.runner import run_case
from cosim.sweeps.spec import SweepSpec
from fmu.exporting.export import export_fmu
from tests.conftest import DIAGRAMS

PAPER = DIAGRAMS / "gierlak2019.yaml"
FMU_PLANT = DIAGRAMS / "gierlak2019_fmu_plant.yaml"
SIGN_AT_STAGES = ["arm.zero_crossings=false", "surface.zero_crossings=false"]


def split_and_continue(diagram, t_split: float, **options):
    """(the whole run, the first part with its state, the continuation from that state)."""
    full = diagram.simulate(**options)
    first = diagram.simulate(t_end=t_split, keep_state=True, **options)
    assert first.state is not None and first.state.time == pytest.approx(t_split)
    return full, first, diagram.simulate(start=first.state, **options)


def assert_continues(full, first, rest) -> None:
    k = len(first.time) - 1  # the split point is the first row of the continuation
    assert rest.status == "completed", rest.message
    assert np.array_equal(rest.time, full.time[k:])
    assert np.array_equal(rest.data, full.data[k:])
    assert np.array_equal(first.data, full.data[:k + 1])
    assert rest.info.get("event_log") == full.info.get("event_log")
    assert rest.info.get("events") == full.info.get("events")


@pytest.mark.parametrize("engine", ["compiled", "python", "interpreted"])
def test_the_paper_split_at_2_s_goes_on_bit_for_bit_on_every_engine(engine):
    diagram = cosim.load(PAPER, ["simulation.t_end=5"])
    full, first, rest = split_and_continue(diagram, 2.0, engine=engine)
    assert full.info["events"] > first.info["events"] > 0  # events on both sides of the split
    assert first.state.engine == engine
    assert_continues(full, first, rest)


@pytest.mark.parametrize("engine", ["compiled", "python", "interpreted"])
def test_a_diagram_with_a_sampled_block_goes_on_bit_for_bit(engine):
    diagram = cosim.load(DIAGRAMS / "sampled_pi_motor.yaml")
    full, first, rest = split_and_continue(diagram, 1.234, engine=engine)  # between sample hits: held values
    assert_continues(full, first, rest)


def test_a_state_file_continued_in_a_new_process_gives_the_same_numbers(tmp_path):
    diagram = cosim.load(PAPER, ["simulation.t_end=5"])
    saved = diagram.simulate(t_end=2.0, keep_state=True).state.save(tmp_path / "at_2s.npz")
    code = (f"import cosim, numpy as np; r = cosim.load({str(PAPER)!r}).simulate(t_end=5, start={str(saved)!r}); "
            f"np.save({str(tmp_path / 'rest.npy')!r}, r.data)")
    subprocess.run([sys.executable, "-c", code], check=True, cwd=Path(__file__).resolve().parents[3])
    assert np.array_equal(np.load(tmp_path / "rest.npy"), diagram.simulate().data[2000:])


@pytest.fixture(scope="module")
def plants(tmp_path_factory):
    folder = tmp_path_factory.mktemp("plants")
    paper = cosim.load(PAPER)
    # without the end point's stuck mode: its lam does not depend on u, so no loop keeps the compiled loop away
    plain = cosim.load(PAPER, ["arm.tip_dynamics=false", "surface.stiction=false"])
    return {"events": export_fmu(paper, ["arm", "surface"], folder / "events.fmu"),
            "plain": export_fmu(plain, ["arm", "surface"], folder / "plain.fmu"),
            "sign": export_fmu(cosim.load(PAPER, SIGN_AT_STAGES), ["arm", "surface"], folder / "sign.fmu")}


@pytest.mark.parametrize("plant, interface, engine", [
    ("events", "me", "interpreted"),  # the FMU's switches located by the master, its modes in its FMU state
    ("plain", "me", "hybrid"),  # ... located by the compiled loop
    ("sign", "cs", "hybrid"),  # the CS FMU stepped by the compiled loop
    ("sign", "me", "hybrid"),  # the ME FMU integrated by the compiled loop
    ("sign", "cs", "interpreted"),
])
def test_the_fmu_plant_goes_on_bit_for_bit_through_its_serialised_fmu_state(plants, plant, interface, engine):
    overrides = [f"plant.path={plants[plant]}", f"plant.interface={interface}", "simulation.t_end=2"]
    with cosim.load(FMU_PLANT, overrides) as diagram:
        options = {"engine": "auto" if engine == "hybrid" else engine}
        full, first, rest = split_and_continue(diagram, 0.8, **options)
    assert first.state.engine == engine and "plant" in first.state.blocks
    assert_continues(full, first, rest)


def test_the_python_master_around_a_compiled_kernel_goes_on_bit_for_bit(plants):
    overrides = [f"plant.path={plants['sign']}", "plant.interface=cs", "simulation.t_end=2"]
    with cosim.load(FMU_PLANT, overrides) as diagram:
        kernel = diagram.generated_model("hybrid")
        full = Master(diagram, diagram.simulation, kernel=kernel).run()
        first = Master(diagram, cosim.Simulation(t_end=0.8, step=0.001), kernel=kernel).run(keep_state=True)
        rest = Master(diagram, diagram.simulation, kernel=kernel).run(start=first.state)
    assert first.state.engine == "hybrid"
    assert_continues(full, first, rest)


def test_a_state_refuses_another_diagram_another_step_another_engine_and_a_file_that_is_not_one(tmp_path):
    state = cosim.load(PAPER).simulate(t_end=0.5, keep_state=True).state
    with pytest.raises(StateError, match="saved from diagram 'gierlak2019', whose structure differs"):
        cosim.load(DIAGRAMS / "stick_slip.yaml").simulate(start=state)
    with pytest.raises(StateError, match="saved at step 0.001 s; this run's step is 0.0005 s"):
        cosim.load(PAPER).simulate(start=state, step=0.0005)
    with pytest.raises(StateError, match="saved by the compiled engine; continue it with engine='compiled'"):
        cosim.load(PAPER).simulate(start=state, engine="interpreted")
    with pytest.raises(StateError, match="after this run's end"):
        cosim.load(PAPER).simulate(start=state, t_end=0.25)
    (tmp_path / "junk.npz").write_text("not a state")
    with pytest.raises(StateError, match="not a state file"):
        SimulationState.load(tmp_path / "junk.npz")
    # parameter values may change (the structure does not): other force gains from the same state
    other = cosim.load(PAPER, ["controller.K_D_n=0.003"]).simulate(t_end=2.0, start=state)
    same = cosim.load(PAPER).simulate(t_end=2.0, start=state)
    assert other.status == "completed" and not np.array_equal(other["controller.e"], same["controller.e"])
    assert np.array_equal(other["arm.q"][0], same["arm.q"][0])  # the same state to start from


def test_the_command_line_saves_and_continues_a_state(tmp_path, capsys):
    state = tmp_path / "at_1s.npz"
    assert main(["run", str(PAPER), "--set", "simulation.t_end=1", "--save-state", str(state),
                 "--out", str(tmp_path / "a"), "--no-progress"]) == 0
    assert f"state at t = 1 s in {state}" in capsys.readouterr().out
    assert main(["run", str(PAPER), "--set", "simulation.t_end=3", "--from-state", str(state),
                 "--out", str(tmp_path / "b"), "--no-progress"]) == 0
    assert main(["run", str(PAPER), "--set", "simulation.t_end=3", "--out", str(tmp_path / "c"),
                 "--no-progress"]) == 0
    continued = cosim.read_results(tmp_path / "b" / "results.csv")
    whole = cosim.read_results(tmp_path / "c" / "results.csv")
    assert continued.time[0] == 1.0 and np.array_equal(continued.data, whole.data[1000:])
    capsys.readouterr()
    assert main(["run", str(DIAGRAMS / "stick_slip.yaml"), "--from-state", str(state), "--out",
                 str(tmp_path / "d"), "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert "structure differs" in err and "Traceback" not in err


def test_every_case_of_a_sweep_can_start_from_one_state(tmp_path):
    state = cosim.load(PAPER).simulate(t_end=1.0, keep_state=True).state.save(tmp_path / "trained.npz")
    (tmp_path / "sweep.yaml").write_text(f"""
sweep:
  diagram: {PAPER}
  start: trained.npz
  set: [simulation.t_end=2]
  grid: {{controller.K_D_n: [0.00173, 0.003]}}
metrics:
  force_rms: {{rms: "controller.e[1]", window: [1, 2]}}
""")
    spec = SweepSpec.from_file(tmp_path / "sweep.yaml")
    assert spec.start == state and spec.check() == 2
    cases = spec.cases()
    rows = [run_case(str(PAPER), spec.overrides, case, spec.metrics, start=str(spec.start)) for case in cases]
    assert [row["status"] for row in rows] == ["completed", "completed"]
    whole = cosim.load(PAPER, ["simulation.t_end=2"]).simulate()
    window = (whole.time >= 1) & (whole.time < 2)
    assert rows[0]["force_rms"] == np.sqrt(np.mean(whole["controller.e[1]"][window] ** 2))  # the paper's gains
    assert rows[1]["force_rms"] != rows[0]["force_rms"]


@pytest.mark.parametrize("engine", ["auto", "interpreted"])
def test_an_fmu_that_cannot_serialise_its_state_says_so_and_keeps_the_rows(plants, engine):
    overrides = [f"plant.path={plants['sign']}", "plant.interface=cs", "simulation.t_end=0.2"]
    with cosim.load(FMU_PLANT, overrides) as diagram:
        diagram.blocks["plant"].fmu_interface.description.coSimulation.canSerializeFMUstate = False
        result = diagram.simulate(keep_state=True, engine=engine)
    assert result.state is None and result.status == "failed"
    assert "block 'plant'" in result.message and "cannot serialise its state" in result.message
    assert len(result.time) == 201


@pytest.mark.parametrize("plant, interface", [("events", "me"), ("sign", "cs")])
def test_an_fmu_plant_state_file_goes_on_in_a_new_process(plants, tmp_path, plant, interface):
    """The FMU's serialised state restored into an instance of a new process (both run by the
    compiled loop: the model-exchange plant with its switches inside, the co-simulation plant)."""
    overrides = [f"plant.path={plants[plant]}", f"plant.interface={interface}", "simulation.t_end=1.5"]
    with cosim.load(FMU_PLANT, overrides) as diagram:
        full = diagram.simulate()
        saved = diagram.simulate(t_end=0.6, keep_state=True).state.save(tmp_path / "at_0.6s.npz")
    code = (f"import cosim, numpy as np\nwith cosim.load({str(FMU_PLANT)!r}, {overrides!r}) as d:\n"
            f"    r = d.simulate(start={str(saved)!r})\nnp.save({str(tmp_path / 'rest.npy')!r}, r.data)")
    subprocess.run([sys.executable, "-c", code], check=True, cwd=Path(__file__).resolve().parents[3])
    assert np.array_equal(np.load(tmp_path / "rest.npy"), full.data[600:])
