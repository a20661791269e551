"""The `cosim` command line: run, check, --set, blocks, schema, plot."""

from __future__ import annotations

import json

import numpy as np
import pytest

import cosim
from cosim.cli import main
from tests.conftest import DIAGRAMS, UNSTABLE_DIAGRAM

SHIPPED = sorted(DIAGRAMS.glob("*.yaml"))


@pytest.fixture(scope="module")
def exported_plant(tmp_path_factory):
    """The FMU that diagrams/gierlak2019_fmu_plant.yaml uses, produced as its README says."""
    out = tmp_path_factory.mktemp("plant") / "gierlak2019_plant.fmu"
    assert main(["export-fmu", str(DIAGRAMS / "gierlak2019.yaml"), "--blocks", "arm,surface", "-o", str(out)]) == 0
    return out


@pytest.mark.parametrize("path", SHIPPED, ids=[p.name for p in SHIPPED])
def test_cosim_check_accepts_every_shipped_diagram(path, capsys, request):
    overrides = []
    if "../results/gierlak2019_plant.fmu" in path.read_text():
        overrides = ["--set", f"plant.path={request.getfixturevalue('exported_plant')}"]
        capsys.readouterr()
    assert main(["check", str(path), *overrides]) == 0
    assert capsys.readouterr().out.startswith("ok:")


def test_cosim_run_writes_results_and_run_json(tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["run", str(DIAGRAMS / "spring_mass.yaml"), "--out", str(out), "--plot",
                 "--set", "simulation.t_end=2", "--set", "k=10"]) == 0
    assert "completed: 2001 samples" in capsys.readouterr().out
    info = json.loads((out / "run.json").read_text())
    assert info["status"] == "completed"
    assert info["t_end"] == 2.0 and info["step"] == 0.001 and info["solver"] == "rk4"
    assert info["parameters"]["plant"]["A"] == [[0.0, 1.0], [-10.0, -0.4]]
    assert info["overrides"] == ["simulation.t_end=2", "k=10"]
    assert len(info["diagram_sha256"]) == 64 and info["wall_time_s"] > 0
    assert (out / "plot.png").stat().st_size > 1000
    table = np.loadtxt(out / "results.csv", delimiter=",", skiprows=1)
    assert table.shape == (2001, 3)


def test_set_overrides_are_typed_and_range_checked(capsys):
    path = str(DIAGRAMS / "spring_mass.yaml")
    diagram = cosim.load(path, ["scale.k=7", "plant.x0=[0.3, 0.0]", "simulation.solver=heun"])
    assert float(diagram.blocks["scale"].params.k) == 7.0
    assert diagram.blocks["plant"].x0.tolist() == [0.3, 0.0]
    assert diagram.simulation.solver == "heun"
    assert main(["check", path, "--set", "force.t_step=soon"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("--set force.t_step=soon: error:") and "expected a number" in err
    assert main(["check", path, "--set", "forse.t_step=1"]) == 2
    assert "did you mean: force?" in capsys.readouterr().err
    assert main(["check", path, "--set", "simulation.step=0"]) == 2
    assert "simulation.step must be a number > 0" in capsys.readouterr().err


def test_a_diverging_run_still_writes_results_and_exits_1(tmp_path, diagram_file, capsys):
    path = diagram_file(UNSTABLE_DIAGRAM)
    assert main(["run", str(path), "--out", str(tmp_path / "o")]) == 1
    captured = capsys.readouterr()
    assert "run diverged" in captured.err and "plant.y" in captured.err
    info = json.loads((tmp_path / "o" / "run.json").read_text())
    assert info["status"] == "diverged" and info["samples"] > 100


def test_blocks_lists_the_library_and_shows_one_block(capsys):
    assert main(["blocks"]) == 0
    listing = capsys.readouterr().out
    for name in ("Constant", "Step", "Sine", "Gain", "Sum", "Product", "Saturation", "Integrator",
                 "TransferFunction", "StateSpace", "ZeroOrderHold", "UnitDelay", "Mux", "Demux"):
        assert f"\n{name}:" in "\n" + listing
    assert main(["blocks", "Sine"]) == 0
    detail = capsys.readouterr().out
    assert "frequency_hz: real [Hz], default 1.0 (>= 0)" in detail
    assert "amplitude * sin(2 pi frequency_hz t + phase) + offset" in detail
    assert main(["blocks", "Sinus"]) == 2
    assert "did you mean: Sine" in capsys.readouterr().err


def test_plot_draws_chosen_signals(tmp_path, capsys):
    cosim.run(DIAGRAMS / "spring_mass.yaml", out=tmp_path, overrides=["simulation.t_end=1"])
    assert main(["plot", str(tmp_path), "plant.y", "-o", str(tmp_path / "p.png")]) == 0
    assert (tmp_path / "p.png").stat().st_size > 1000
    assert main(["plot", str(tmp_path), "plant.z"]) == 2
    assert "no recorded signal 'plant.z'" in capsys.readouterr().err
