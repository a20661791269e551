"""Batch runs: variants of one diagram side by side, each equal to its own separate run."""

from __future__ import annotations

import csv

import numpy as np
import pytest

import cosim
from cosim.cli import main
from cosim.engines.batch import parse_batch_values
from tests.conftest import DIAGRAMS, PYTHON_BLOCK_DIAGRAM

PAPER = DIAGRAMS / "gierlak2019.yaml"


def test_a_seed_batch_on_the_compiled_engine_equals_runs_one_by_one():
    diagram = cosim.load(PAPER, overrides=["simulation.t_end=2"])
    batch = diagram.simulate(batch={"controller.seed": range(4)})
    assert batch.engine == "compiled" and len(batch) == 4
    assert [v["controller.seed"] for v in batch.variants] == [0, 1, 2, 3]
    for seed, result in enumerate(batch):
        alone = cosim.load(PAPER, overrides=["simulation.t_end=2", f"controller.seed={seed}"])
        python = alone.simulate(engine="interpreted")
        assert result.status == "completed" and result.columns == python.columns
        assert np.array_equal(result.time, python.time)
        scale = np.maximum(np.abs(python.data).max(axis=0), 1e-300)
        assert np.max(np.abs(result.data - python.data) / scale) <= 1e-12
    assert not np.array_equal(batch[0]["controller.U_nn"], batch[1]["controller.U_nn"])
    assert batch.stack("surface.F_n").shape == (4, 2001)  # a scalar signal: (variants, samples)


def test_keys_are_zipped_and_a_structural_change_compiles_its_own_library():
    diagram = cosim.load(PAPER, overrides=["simulation.t_end=0.5"])
    batch = diagram.simulate(batch={"controller.robust": ["sign", "boundary_layer"], "surface.Ke": [1333.0, 2000.0]})
    for values, result in zip(batch.variants, batch):
        alone = cosim.load(PAPER, overrides=["simulation.t_end=0.5", f"controller.robust={values['controller.robust']}",
                                             f"surface.Ke={values['surface.Ke']}"]).simulate()
        assert np.array_equal(result.data, alone.data)


def test_a_diagram_the_compiled_engine_cannot_run_batches_on_the_python_master():
    diagram = cosim.load_text(PYTHON_BLOCK_DIAGRAM)
    batch = diagram.simulate(batch={"force.force": [1.0, 3.0]})
    assert batch.engine == "interpreted"
    for force, result in zip([1.0, 3.0], batch):
        alone = cosim.load_text(PYTHON_BLOCK_DIAGRAM, overrides=[f"force.force={force}"])
        assert np.array_equal(result.data, alone.simulate().data)


def test_bad_batches_name_the_key_block_and_parameter():
    diagram = cosim.load(PAPER, overrides=["simulation.t_end=0.01"])
    with pytest.raises(cosim.CosimError, match=r"equal numbers of values .* controller.seed: 2, surface.Ke: 1"):
        diagram.simulate(batch={"controller.seed": [1, 2], "surface.Ke": [1.0]})
    with pytest.raises(cosim.CosimError, match=r"block 'controller': parameter 'seed': value -1 out of range"):
        diagram.simulate(batch={"controller.seed": [-1]})
    with pytest.raises(cosim.CosimError, match="no block 'wheel'"):
        diagram.simulate(batch={"wheel.radius": [1.0]})
    assert parse_batch_values("controller.seed=2:8:2") == ("controller.seed", [2, 4, 6])
    assert parse_batch_values("surface.Ke=800,1333.5") == ("surface.Ke", [800, 1333.5])


def test_cosim_run_batch_writes_one_row_per_variant(tmp_path, capsys):
    code = main(["run", str(PAPER), "--out", str(tmp_path), "--set", "simulation.t_end=0.2",
                 "--batch", "controller.seed=0:3", "--keep-series"])
    assert code == 0
    assert "3 of 3 variants completed on the compiled engine" in capsys.readouterr().out
    rows = list(csv.DictReader((tmp_path / "batch.csv").open()))
    assert [r["controller.seed"] for r in rows] == ["0", "1", "2"] and {r["status"] for r in rows} == {"completed"}
    second = cosim.read_results(tmp_path / "variant_0001")
    assert float(rows[1]["final:surface.F_n"]) == second["surface.F_n"][-1]
    assert main(["run", str(PAPER), "--out", str(tmp_path), "--batch", "controller.seed"]) == 2
    assert "expected block.param=start:stop" in capsys.readouterr().err
