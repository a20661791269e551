"""The compiled engine: fully symbolic diagrams run as one generated C loop, equal to the Python master."""

from __future__ import annotations

import numpy as np
import pytest

import cosim
from cosim.compiled import why_not_compiled
from tests.conftest import DIAGRAMS


@pytest.fixture(autouse=True)
def private_cache(tmp_path, monkeypatch):
    monkeypatch.setenv("COSIM_CACHE", str(tmp_path / "cache"))


def test_the_benchmark_model_compiled_equals_the_python_master_over_50_s():
    diagram = cosim.load(DIAGRAMS / "benchmark_arm_pd.yaml")
    compiled = diagram.simulate()
    python = diagram.simulate(engine="python")
    assert compiled.info["engine"] == "compiled" and python.info["engine"] == "python"
    assert compiled.columns == python.columns and compiled.data.shape == python.data.shape == (50001, 8)
    assert np.array_equal(compiled.time, python.time)
    assert np.max(np.abs(compiled.data - python.data)) <= 1e-12 * max(1.0, np.max(np.abs(python.data)))
    assert compiled.wall_time * 20 < python.wall_time


def test_a_second_load_reuses_the_compiled_library(tmp_path):
    first = cosim.load(DIAGRAMS / "benchmark_arm_pd.yaml").simulate(t_end=0.1)
    again = cosim.load(DIAGRAMS / "benchmark_arm_pd.yaml").simulate(t_end=0.1)
    assert first.info["cached"] is False and again.info["cached"] is True
    assert again.info["compile_s"] < 1.0
    assert np.array_equal(first.data, again.data)


def test_diagrams_with_python_blocks_run_on_the_python_master_and_say_why(tmp_path):
    diagram = cosim.load(DIAGRAMS / "gierlak2019.yaml")
    reason = why_not_compiled(diagram)
    assert reason.endswith("has no symbolic equations")
    result = diagram.simulate(t_end=0.01)
    assert result.info["engine"] == "python" and result.info["python_because"] == reason
    with pytest.raises(ValueError, match="cannot run diagram 'gierlak2019'"):
        diagram.simulate(t_end=0.01, engine="compiled")
    cosim.run(DIAGRAMS / "benchmark_arm_pd.yaml", out=tmp_path, overrides=["simulation.t_end=0.1"])
    assert '"engine": "compiled"' in (tmp_path / "run.json").read_text()


def test_the_compiled_engine_stops_at_the_first_non_finite_value():
    text = (DIAGRAMS / "benchmark_arm_pd.yaml").read_text().replace("Kp: 20.0", "Kp: 1.0e9")  # RK4 unstable at h = 1 ms
    diagram = cosim.load_text(text)
    compiled, python = diagram.simulate(), diagram.simulate(engine="python")
    assert compiled.status == python.status == "diverged"
    assert len(compiled.time) == len(python.time)
    assert np.isfinite(compiled.data).all()
