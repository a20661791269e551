"""The python engine: the compiled engine's loop generated as Python. It needs no compiler and
gives the compiled and the interpreted engines' numbers, bit for bit."""

from __future__ import annotations

import signal

import numpy as np
import pytest

import cosim
from cosim.engines.codegen.python import PythonModel
from tests.conftest import DIAGRAMS


def test_the_benchmark_model_on_the_python_engine_is_bit_identical_to_compiled_and_interpreted():
    diagram = cosim.load(DIAGRAMS / "benchmark_arm_pd.yaml", ["simulation.t_end=10"])
    python = diagram.simulate(engine="python")
    assert python.info["engine"] == "python" and python.status == "completed"
    assert python.data.shape == (10001, 8)
    assert np.array_equal(python.data, diagram.simulate(engine="compiled").data)
    assert np.array_equal(python.data, diagram.simulate(engine="interpreted").data)


def test_the_papers_scenario_on_the_python_engine_equals_the_other_engines_over_its_first_3_s():
    diagram = cosim.load(DIAGRAMS / "gierlak2019.yaml", overrides=["simulation.t_end=3"])
    python = diagram.simulate(engine="python")
    assert len(python.columns) == 44  # with ddc_free, mobility
    assert np.array_equal(python.data, diagram.simulate(engine="compiled").data)
    assert np.array_equal(python.data, diagram.simulate(engine="interpreted").data)


def test_a_second_load_runs_the_cached_source_without_sympy(monkeypatch, fresh_cache):
    first = cosim.load(DIAGRAMS / "benchmark_arm_pd.yaml").simulate(t_end=1.0, engine="python")

    def no_generation(*args):
        raise AssertionError("generated again")

    monkeypatch.setattr(PythonModel, "_generate", no_generation)
    again = cosim.load(DIAGRAMS / "benchmark_arm_pd.yaml").simulate(t_end=1.0, engine="python")
    assert first.info["cached"] is False and again.info["cached"] is True
    assert np.array_equal(first.data, again.data)


def test_without_a_c_compiler_auto_runs_the_python_engine_and_says_why(monkeypatch):
    monkeypatch.setattr("cosim.engines.choose.has_c_compiler", lambda: False)
    result = cosim.load(DIAGRAMS / "benchmark_arm_pd.yaml").simulate(t_end=0.5)
    assert result.info["engine"] == "python" and result.info["python_because"] == "no C compiler (gcc)"


def test_a_guard_stops_the_python_engine_with_the_interpreted_masters_message():
    diagram = cosim.load(DIAGRAMS / "gierlak2019.yaml", overrides=["motion.c0=0.45", "simulation.t_end=10"])
    python, interpreted = diagram.simulate(engine="python"), diagram.simulate(engine="interpreted")
    assert python.status == interpreted.status == "failed"
    assert python.message == interpreted.message and "block 'controller' at t = " in python.message
    assert np.array_equal(python.data, interpreted.data)


def test_the_python_engine_stops_at_the_first_non_finite_value_like_the_compiled_one():
    text = (DIAGRAMS / "benchmark_arm_pd.yaml").read_text().replace("Kp: 20.0", "Kp: 1.0e9")  # RK4 unstable
    diagram = cosim.load_text(text)
    python, compiled = diagram.simulate(engine="python"), diagram.simulate(engine="compiled")
    assert python.status == "diverged" and compiled.status == "diverged"
    assert np.array_equal(python.data, compiled.data) and np.isfinite(python.data).all()
    assert len(python.time) < 50001


@pytest.mark.parametrize("engine, t_end", [("python", 300), ("compiled", 3000)])
def test_an_interrupted_run_keeps_the_rows_it_has_and_says_where_it_stopped(engine, t_end):
    """Ctrl-C (here SIGALRM raising KeyboardInterrupt) 0.3 s into a run of a few seconds."""
    diagram = cosim.load(DIAGRAMS / "benchmark_arm_pd.yaml",
                         overrides=[f"simulation.t_end={t_end}", "simulation.record_every=10"])
    diagram.simulate(t_end=0.01, engine=engine)  # generated and loaded before the clock starts

    def interrupt(*args):
        raise KeyboardInterrupt

    previous = signal.signal(signal.SIGALRM, interrupt)
    signal.setitimer(signal.ITIMER_REAL, 0.3)
    try:
        result = diagram.simulate(engine=engine)
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)
    assert result.status == "interrupted" and 0 < len(result.time) < t_end * 100
    stopped = float(result.message.removeprefix("interrupted at t = ").removesuffix(" s"))
    printed = 5e-6 * abs(stopped)  # the message prints t to 6 significant digits
    assert result.time[-1] - printed <= stopped <= result.time[-1] + 0.01 + printed
    full = diagram.simulate(t_end=result.time[-1], engine=engine)
    assert np.array_equal(full.data, result.data)
