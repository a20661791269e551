"""diagrams/gierlak2019_fmu_plant.yaml: the scenario with arm + surface replaced by their exported FMU."""

from __future__ import annotations

import numpy as np
import pytest

import cosim
from cosim.analysis.metrics import max_abs_difference
from cosim.cli import main
from tests.conftest import DIAGRAMS
from tests.diagrams.conftest import cycle_rms

FMU_DIAGRAM = DIAGRAMS / "gierlak2019_fmu_plant.yaml"
#: the plant's sgn evaluated at every stage, in the FMU and natively (with its switches located as
#: events inside the FMU, co-simulation stops at 2.53 s: README "Friction and contact as events")
SIGN_AT_STAGES = ["arm.zero_crossings=false", "surface.zero_crossings=false"]


@pytest.fixture(scope="module")
def plant(tmp_path_factory):
    """The README's way to produce the FMU the diagram names."""
    out = tmp_path_factory.mktemp("plant") / "gierlak2019_plant.fmu"
    sets = [text for override in SIGN_AT_STAGES for text in ("--set", override)]
    assert main(["export-fmu", str(DIAGRAMS / "gierlak2019.yaml"), *sets, "--blocks", "arm,surface", "-o",
                 str(out)]) == 0
    return out


@pytest.fixture(scope="module")
def reference():
    return None, cosim.load(DIAGRAMS / "gierlak2019.yaml", SIGN_AT_STAGES).simulate()


def _run(plant, *overrides):
    with cosim.load(FMU_DIAGRAM, [f"plant.path={plant}", *overrides]) as diagram:
        return diagram.simulate()


def test_through_model_exchange_the_fmu_plant_reproduces_the_native_run(plant, reference):
    _, native = reference
    result = _run(plant)
    assert result.status == "completed"
    assert max_abs_difference(native.time, native["arm.c"], result.time, result["plant.c"], until=3.0) <= 1e-6
    assert max_abs_difference(native.time, native["surface.F_n"], result.time, result["plant.F_n"], until=3.0) <= 1e-6
    ratio = cycle_rms(result) / cycle_rms(native)
    assert np.all(np.abs(ratio - 1.0) < 0.15), ratio


def test_through_co_simulation_at_the_same_step_the_difference_is_the_held_torque(plant, reference):
    _, native = reference
    result = _run(plant, "plant.interface=cs")
    assert result.status == "completed"
    # measured: 2.3e-4 m and 0.075 N over the first 3 s; the per-cycle RMS errors grow by up to 17 %
    assert max_abs_difference(native.time, native["arm.c"], result.time, result["plant.c"], until=3.0) <= 1e-3
    assert max_abs_difference(native.time, native["surface.F_n"], result.time, result["plant.F_n"], until=3.0) <= 0.3
    ratio = cycle_rms(result) / cycle_rms(native)
    assert np.all(np.abs(ratio - 1.0) < 0.3), ratio


def test_with_the_torque_held_in_both_co_simulation_matches_the_native_plant_to_rounding(plant):
    sampled = ["controller.sample_time=0.001", "simulation.t_end=3"]
    fmu = _run(plant, "plant.interface=cs", *sampled)
    native = cosim.load(DIAGRAMS / "gierlak2019.yaml", [*sampled, *SIGN_AT_STAGES]).simulate()
    assert max_abs_difference(native.time, native["arm.c"], fmu.time, fmu["plant.c"], until=3.0) <= 1e-9
    assert max_abs_difference(native.time, native["surface.F_n"], fmu.time, fmu["plant.F_n"], until=3.0) <= 1e-9 * 1333


def test_with_a_co_simulation_plant_the_rest_runs_compiled_and_equals_the_python_master(plant):
    with cosim.load(FMU_DIAGRAM, [f"plant.path={plant}", "plant.interface=cs", "simulation.t_end=3"]) as diagram:
        hybrid = diagram.simulate()
        python = diagram.simulate(engine="interpreted")
    assert hybrid.info["engine"] == "hybrid" and hybrid.info["compiled_blocks"] == ["controller", "force", "motion"]
    assert hybrid.info["external_blocks_stepped_by"] == "compiled loop"
    assert np.array_equal(hybrid.data, python.data)
    assert python.info["engine"] == "interpreted" and hybrid.status == python.status == "completed"
    scale = np.maximum(np.abs(python.data).max(axis=0), 1e-300)
    assert np.max(np.abs(hybrid.data - python.data) / scale) <= 1e-12


def test_a_guard_in_the_compiled_rest_stops_a_hybrid_run_like_the_python_master(plant):
    overrides = [f"plant.path={plant}", "plant.interface=cs", "motion.c0=0.45", "simulation.t_end=10"]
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


def test_an_fmu_call_failing_inside_the_compiled_loop_stops_the_run_naming_block_call_and_time(plant, monkeypatch):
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
                                      [f"plant.path={plant}", "plant.interface=cs", "simulation.t_end=1"])
    assert failed.info["external_blocks_stepped_by"] == "compiled loop"
    assert failed.status == "failed" and failed.message.startswith("block 'plant' at t = 0.5 s: ")
    assert "fmi2DoStep returned ERROR" in failed.message
    assert failed.time[-1] == 0.5 and np.array_equal(failed.data, full.data[:len(failed.time)])


def test_a_model_exchange_plant_is_integrated_by_the_compiled_loop_bit_for_bit_as_the_python_master(plant):
    """The ME FMU (no event indicators: the plant's sgn at every stage) is called through its
    entry points by the compiled loop at every Runge-Kutta stage, where the interpreted master
    calls it (set time, states, inputs; get outputs or derivatives; completedIntegratorStep)."""
    with cosim.load(FMU_DIAGRAM, [f"plant.path={plant}", "simulation.t_end=3"]) as diagram:
        hybrid = diagram.simulate()
        python = diagram.simulate(engine="interpreted")
    assert hybrid.info["engine"] == "hybrid" and hybrid.info["external_blocks_stepped_by"] == "compiled loop"
    assert hybrid.status == python.status == "completed"
    assert np.array_equal(hybrid.data, python.data)


def test_the_default_plant_with_event_indicators_has_them_located_by_the_compiled_loop_bit_for_bit(tmp_path):
    """The paper's default export: the plant's switches are the FMU's event indicators. The C
    locator locates them, steps onto the FMU's time events and runs its event mode, as the
    interpreted master does: the same numbers and the same event log (measured over 50 s too:
    248 events, bit-identical)."""
    plant = tmp_path / "plant.fmu"
    assert main(["export-fmu", str(DIAGRAMS / "gierlak2019.yaml"), "--blocks", "arm,surface", "-o", str(plant)]) == 0
    with cosim.load(FMU_DIAGRAM, [f"plant.path={plant}", "simulation.t_end=3"]) as diagram:
        hybrid = diagram.simulate()
        python = diagram.simulate(engine="interpreted")
    assert hybrid.info["engine"] == "hybrid" and hybrid.info["external_blocks_stepped_by"] == "compiled loop"
    assert hybrid.status == python.status == "completed"
    assert hybrid.info["events"] == python.info["events"] > 10
    assert [row[:3] for row in hybrid.info["event_log"]] == [row[:3] for row in python.info["event_log"]]
    assert any(row[2] == "time event" for row in hybrid.info["event_log"])
    assert np.array_equal(hybrid.data, python.data)


def test_a_model_exchange_call_failing_inside_the_compiled_loop_names_block_call_and_time(plant, monkeypatch):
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
                                      [f"plant.path={plant}", "simulation.t_end=1"])
    assert failed.info["external_blocks_stepped_by"] == "compiled loop"
    assert failed.status == "failed" and failed.message.startswith("block 'plant' at t = 0.5")
    assert "fmi2GetDerivatives returned ERROR" in failed.message
    assert len(failed.time) >= 500 and np.array_equal(failed.data, full.data[:len(failed.time)])


def test_an_fmi3_co_simulation_plant_is_stepped_by_the_compiled_loop_as_the_fmi2_one(plant, tmp_path):
    """FMI 3.0 (fmi3SetFloat64 / GetFloat64 / DoStep through the same handle): the same numbers as
    the interpreted engine and as the FMI 2.0 export of the same plant. Its scalar u[1], u[2]
    group into the port u as FMI 2.0's do."""
    plant3 = tmp_path / "plant3.fmu"
    sets = [text for override in SIGN_AT_STAGES for text in ("--set", override)]
    assert main(["export-fmu", str(DIAGRAMS / "gierlak2019.yaml"), *sets, "--blocks", "arm,surface", "--fmi", "3",
                 "-o", str(plant3)]) == 0
    runs = {}
    for name, path in (("fmi3", plant3), ("fmi2", plant)):
        with cosim.load(FMU_DIAGRAM, [f"plant.path={path}", "plant.interface=cs", "simulation.t_end=2"]) as diagram:
            runs[name] = diagram.simulate()
            if name == "fmi3":
                runs["interpreted"] = diagram.simulate(engine="interpreted")
    assert runs["fmi3"].info["external_blocks_stepped_by"] == "compiled loop"
    assert np.array_equal(runs["fmi3"].data, runs["interpreted"].data)
    assert np.array_equal(runs["fmi3"].data, runs["fmi2"].data)


def test_an_fmi3_model_exchange_plant_with_its_events_runs_in_the_compiled_loop_as_the_fmi2_one(tmp_path):
    plants = {}
    for version in ("2", "3"):
        plants[version] = tmp_path / f"plant{version}.fmu"
        assert main(["export-fmu", str(DIAGRAMS / "gierlak2019.yaml"), "--blocks", "arm,surface", "--fmi", version,
                     "-o", str(plants[version])]) == 0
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
