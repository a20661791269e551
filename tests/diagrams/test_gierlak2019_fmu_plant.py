"""diagrams/gierlak2019_fmu_plant.yaml: the scenario with arm + surface replaced by their exported FMU."""

from __future__ import annotations

import logging
import re

import numpy as np
import pytest

import cosim
from cosim.analysis.metrics import max_abs_difference
from cosim.cli import main
from fmu.importing.logs import set_fmu_logging
from tests.conftest import DIAGRAMS
from tests.diagrams.conftest import cycle_rms

FMU_DIAGRAM = DIAGRAMS / "gierlak2019_fmu_plant.yaml"
#: the plant without the end point's stiction and the arm's tip dynamics (its outputs then do not
#: depend on the torque: no algebraic loop through the controller), for the tests of the compiled
#: loop stepping and integrating FMUs, which runs no loop through an external block
PLAIN = ["arm.tip_dynamics=false", "surface.stiction=false"]
#: the plant stepped by the compiled loop (the diagram's direct_feedthrough: false has the Python
#: master step it, reading its outputs as the last doStep left them)
COMPILED_STEPS = ["plant.direct_feedthrough=true"]


def _export(out, *overrides: str, fmi: str = "2"):
    sets = [text for override in overrides for text in ("--set", override)]
    assert main(["export-fmu", str(DIAGRAMS / "gierlak2019.yaml"), *sets, "--blocks", "arm,surface", "--fmi", fmi,
                 "-o", str(out)]) == 0
    return out


@pytest.fixture(scope="module")
def plant(tmp_path_factory):
    """The README's way to produce the FMU the diagram names (end-point stiction, events located)."""
    return _export(tmp_path_factory.mktemp("plant") / "gierlak2019_plant.fmu")


@pytest.fixture(scope="module")
def plain_plant(tmp_path_factory):
    return _export(tmp_path_factory.mktemp("plain") / "plain_plant.fmu", *PLAIN)


@pytest.fixture(scope="module")
def reference():
    return None, cosim.load(DIAGRAMS / "gierlak2019.yaml").simulate()


def _run(plant, *overrides):
    with cosim.load(FMU_DIAGRAM, [f"plant.path={plant}", *overrides]) as diagram:
        return diagram.simulate()


def test_through_model_exchange_the_fmu_plant_reproduces_the_native_run(plant, reference):
    """The loop plant.lam -> controller -> plant.u (the stuck end point's holding force depends on
    the torque) solved by the interpreted master through the FMU, its event mode one pass per
    pass of the master's event iteration; measured over 3 s: 5.6e-11 m, 7.4e-8 N."""
    _, native = reference
    result = _run(plant, "simulation.t_end=3")
    assert result.status == "completed", result.message
    assert result.info["engine"] == "interpreted"
    assert result.info["loops"][0]["loop"] == "plant.lam -> controller.lam -> controller.u -> plant.u"
    assert max_abs_difference(native.time, native["arm.c"], result.time, result["plant.c"], until=3.0) <= 1e-9
    assert max_abs_difference(native.time, native["surface.F_n"], result.time, result["plant.F_n"], until=3.0) <= 1e-6


def test_through_co_simulation_the_plant_runs_50_s_and_differs_by_the_held_torque(plant, reference):
    _, native = reference
    result = _run(plant, "plant.interface=cs")
    assert result.status == "completed" and result.time[-1] == 50.0, result.message
    # measured: 5.3e-5 m and 0.070 N over the first 3 s; the per-cycle RMS errors within 7 %
    assert max_abs_difference(native.time, native["arm.c"], result.time, result["plant.c"], until=3.0) <= 5e-4
    assert max_abs_difference(native.time, native["surface.F_n"], result.time, result["plant.F_n"], until=3.0) <= 0.3
    ratio = cycle_rms(result) / cycle_rms(native)
    assert np.all(np.abs(ratio - 1.0) < 0.2), ratio


def _fmu_events(records) -> list[tuple[float, str]]:
    """(time, block) of each event the FMU logged (logEvents), from its last initialisation on
    (the master initialises an FMU twice: once for its start values, once for the run)."""
    rows = []
    for record in records:
        found = re.search(r"event at t = (\S+) s: block (\w+)", record.getMessage())
        if found:
            rows.append((float(found.group(1)), found.group(2)))
    first = max(i for i, row in enumerate(rows) if row == rows[0])
    return rows[first:]


def test_with_the_torque_held_in_both_co_simulation_matches_the_native_plant_to_rounding(tmp_path, caplog):
    """A 1 kHz controller in both: the FMU's doStep (its inputs held, its modes decided anew where
    they jump, its events located) and the native master run one event runtime. Events located to
    1e-13 s (the exported FMU takes the diagram's event_tolerance): measured over 3 s 3.3e-16 m,
    4.4e-13 N, the same 31 events at the same times. (At the default 1e-10 s: 6.3e-14 m, event
    times within 8.1e-11 s, the tolerance: the FMU sums the composed equations in another order,
    and an Illinois iterate where |dc_tau| ~ 1e-17 falls on the other side.)"""
    tight = "simulation.event_tolerance=1e-13"
    plant = _export(tmp_path / "plant.fmu", tight)
    sampled = ["controller.sample_time=0.001", "simulation.t_end=3", tight]
    set_fmu_logging(True)
    try:
        with caplog.at_level(logging.DEBUG, logger="cosim.fmu"):
            fmu = _run(plant, "plant.interface=cs", *sampled)
    finally:
        set_fmu_logging(False)
    native = cosim.load(DIAGRAMS / "gierlak2019.yaml", sampled).simulate()
    assert fmu.status == native.status == "completed"
    assert max_abs_difference(native.time, native["arm.c"], fmu.time, fmu["plant.c"], until=3.0) <= 1e-9
    assert max_abs_difference(native.time, native["surface.F_n"], fmu.time, fmu["plant.F_n"], until=3.0) <= 1e-9 * 1333
    logged = _fmu_events(caplog.records)
    events = [(float(t), block) for t, block, *_ in native.info["event_log"]]
    assert len(logged) == len(events) > 20
    assert [b for _, b in logged] == [b for _, b in events]
    assert max(abs(a - b) for (a, _), (b, _) in zip(logged, events)) <= 1e-12


def test_the_default_plant_in_a_loop_runs_interpreted_and_says_why(plant):
    """The compiled loop solves no loop through an external block: the interpreted master runs it."""
    result = _run(plant, "simulation.t_end=0.01")
    assert result.info["engine"] == "interpreted" and result.status == "completed"
    assert "block 'plant' (FmuBlock) is in an algebraic loop" in result.info["python_because"]


def test_with_a_co_simulation_plant_the_rest_runs_compiled_and_equals_the_python_master(plain_plant):
    # (2 s: the plain plant's end point, without stiction, chatters once it would stick, at 2.24 s)
    with cosim.load(FMU_DIAGRAM, [f"plant.path={plain_plant}", "plant.interface=cs", *COMPILED_STEPS,
                                  "simulation.t_end=2"]) as diagram:
        hybrid = diagram.simulate()
        python = diagram.simulate(engine="interpreted")
    assert hybrid.info["engine"] == "hybrid" and hybrid.info["compiled_blocks"] == ["controller", "force", "motion"]
    assert hybrid.info["external_blocks_stepped_by"] == "compiled loop"
    assert np.array_equal(hybrid.data, python.data)
    assert python.info["engine"] == "interpreted" and hybrid.status == python.status == "completed"
    scale = np.maximum(np.abs(python.data).max(axis=0), 1e-300)
    assert np.max(np.abs(hybrid.data - python.data) / scale) <= 1e-12


def test_a_guard_in_the_compiled_rest_stops_a_hybrid_run_like_the_python_master(plain_plant):
    overrides = [f"plant.path={plain_plant}", "plant.interface=cs", *COMPILED_STEPS, "motion.c0=0.45",
                 "simulation.t_end=10"]
    with cosim.load(FMU_DIAGRAM, overrides) as diagram:
        hybrid = diagram.simulate()
        python = diagram.simulate(engine="interpreted")
    assert hybrid.status == python.status == "failed" and hybrid.message == python.message
    assert "block 'controller' at t = " in hybrid.message and len(hybrid.time) == len(python.time)


def _failing_and_whole(monkeypatch, handle: str, failing, overrides: list[str]):
    """The FMU-plant scenario with FmuBlock's ``handle`` builder replaced by ``failing``, and again
    with the real one (the same diagram, the same FMU)."""
    from fmu.importing.block import FmuBlock

    real = getattr(FmuBlock, handle)
    monkeypatch.setattr(FmuBlock, handle, failing)
    with cosim.load(FMU_DIAGRAM, overrides) as diagram:
        failed = diagram.simulate()
        monkeypatch.setattr(FmuBlock, handle, real)
        return failed, diagram.simulate()


def test_an_fmu_call_failing_inside_the_compiled_loop_stops_the_run_naming_block_call_and_time(plain_plant,
                                                                                                 monkeypatch):
    """fmi2DoStep wrapped to return fmi2Error from t = 0.5 s: the run stops there, keeps the
    rows before, and the message names the block, the FMI call and the time."""
    import ctypes

    from fmu.importing.block import FmuBlock

    real = FmuBlock.fmi2_slave
    prototype = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.c_void_p, ctypes.c_double, ctypes.c_double, ctypes.c_int)
    kept = []

    def failing_from_half_a_second(self):
        handle = real(self)
        do_step = prototype(handle.do_step)
        wrapper = prototype(lambda c, t, h, flag: 3 if t >= 0.5 else do_step(c, t, h, flag))
        kept.append(wrapper)
        handle.do_step = ctypes.cast(wrapper, ctypes.c_void_p).value
        return handle

    failed, full = _failing_and_whole(monkeypatch, "fmi2_slave", failing_from_half_a_second,
                                      [f"plant.path={plain_plant}", "plant.interface=cs", *COMPILED_STEPS,
                                       "simulation.t_end=1"])
    assert failed.info["external_blocks_stepped_by"] == "compiled loop"
    assert failed.status == "failed" and failed.message.startswith("block 'plant' at t = 0.5 s: ")
    assert "fmi2DoStep returned ERROR" in failed.message
    assert failed.time[-1] == 0.5 and np.array_equal(failed.data, full.data[:len(failed.time)])


def test_a_model_exchange_plant_is_integrated_by_the_compiled_loop_bit_for_bit_as_the_python_master(tmp_path):
    """The ME FMU (no event indicators: the plant's sgn at every stage) is called through its
    entry points by the compiled loop at every Runge-Kutta stage, where the interpreted master
    calls it (set time, states, inputs; get outputs or derivatives; completedIntegratorStep)."""
    plant = _export(tmp_path / "signs.fmu", *PLAIN, "arm.zero_crossings=false", "surface.zero_crossings=false")
    with cosim.load(FMU_DIAGRAM, [f"plant.path={plant}", "simulation.t_end=3"]) as diagram:
        hybrid = diagram.simulate()
        python = diagram.simulate(engine="interpreted")
    assert hybrid.info["engine"] == "hybrid" and hybrid.info["external_blocks_stepped_by"] == "compiled loop"
    assert hybrid.status == python.status == "completed"
    assert np.array_equal(hybrid.data, python.data)


def test_a_plant_with_event_indicators_has_them_located_by_the_compiled_loop_bit_for_bit(plain_plant):
    """The plant's switches are the FMU's event indicators. The C locator locates them, steps onto
    the FMU's time events and runs its event mode, as the interpreted master does: the same
    numbers and the same event log."""
    with cosim.load(FMU_DIAGRAM, [f"plant.path={plain_plant}", "simulation.t_end=3"]) as diagram:
        hybrid = diagram.simulate()
        python = diagram.simulate(engine="interpreted")
    assert hybrid.info["engine"] == "hybrid" and hybrid.info["external_blocks_stepped_by"] == "compiled loop"
    assert hybrid.status == python.status == "completed"
    assert hybrid.info["events"] == python.info["events"] > 10
    assert [row[:3] for row in hybrid.info["event_log"]] == [row[:3] for row in python.info["event_log"]]
    assert any(row[2] == "time event" for row in hybrid.info["event_log"])
    assert np.array_equal(hybrid.data, python.data)


def test_a_model_exchange_call_failing_inside_the_compiled_loop_names_block_call_and_time(plain_plant, monkeypatch):
    """fmi2GetDerivatives wrapped to return fmi2Error from t = 0.5 s."""
    import ctypes

    from fmu.importing.block import FmuBlock

    real = FmuBlock.fmi2_model
    prototype = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.c_void_p, ctypes.POINTER(ctypes.c_double), ctypes.c_size_t)
    kept = []

    def failing_from_half_a_second(self):
        handle = real(self)
        get_derivatives = prototype(handle.get_derivatives)
        clock = {"t": 0.0}
        set_time = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.c_void_p, ctypes.c_double)(handle.set_time)

        def timed(c, t):
            clock["t"] = t
            return set_time(c, t)

        wrappers = (ctypes.CFUNCTYPE(ctypes.c_int, ctypes.c_void_p, ctypes.c_double)(timed),
                    prototype(lambda c, dx, n: 3 if clock["t"] >= 0.5 else get_derivatives(c, dx, n)))
        kept.extend(wrappers)
        handle.set_time, handle.get_derivatives = (ctypes.cast(w, ctypes.c_void_p).value for w in wrappers)
        return handle

    failed, full = _failing_and_whole(monkeypatch, "fmi2_model", failing_from_half_a_second,
                                      [f"plant.path={plain_plant}", "simulation.t_end=1"])
    assert failed.info["external_blocks_stepped_by"] == "compiled loop"
    assert failed.status == "failed" and failed.message.startswith("block 'plant' at t = 0.5")
    assert "fmi2GetDerivatives returned ERROR" in failed.message
    assert len(failed.time) >= 500 and np.array_equal(failed.data, full.data[:len(failed.time)])


def test_an_fmi3_co_simulation_plant_is_stepped_by_the_compiled_loop_as_the_fmi2_one(plain_plant, tmp_path):
    """FMI 3.0 (fmi3SetFloat64 / GetFloat64 / DoStep through the same handle): the same numbers as
    the interpreted engine and as the FMI 2.0 export of the same plant. Its scalar u[1], u[2]
    group into the port u as FMI 2.0's do."""
    plant3 = _export(tmp_path / "plant3.fmu", *PLAIN, fmi="3")
    runs = {}
    for name, path in (("fmi3", plant3), ("fmi2", plain_plant)):
        with cosim.load(FMU_DIAGRAM, [f"plant.path={path}", "plant.interface=cs", *COMPILED_STEPS,
                                      "simulation.t_end=2"]) as diagram:
            runs[name] = diagram.simulate()
            if name == "fmi3":
                runs["interpreted"] = diagram.simulate(engine="interpreted")
    assert runs["fmi3"].info["external_blocks_stepped_by"] == "compiled loop"
    assert np.array_equal(runs["fmi3"].data, runs["interpreted"].data)
    assert np.array_equal(runs["fmi3"].data, runs["fmi2"].data)


def test_an_fmi3_model_exchange_plant_with_its_events_runs_in_the_compiled_loop_as_the_fmi2_one(tmp_path):
    plants = {version: _export(tmp_path / f"plant{version}.fmu", *PLAIN, fmi=version) for version in ("2", "3")}
    runs = {}
    for version, path in plants.items():
        with cosim.load(FMU_DIAGRAM, [f"plant.path={path}", "simulation.t_end=2"]) as diagram:
            runs[version] = diagram.simulate()
            if version == "3":
                runs["interpreted"] = diagram.simulate(engine="interpreted")
    assert runs["3"].info["external_blocks_stepped_by"] == "compiled loop" and runs["3"].info["events"] > 3
    assert np.array_equal(runs["3"].data, runs["interpreted"].data)
    assert runs["3"].info["event_log"] == runs["interpreted"].info["event_log"] == runs["2"].info["event_log"]
    assert np.array_equal(runs["3"].data, runs["2"].data)
