"""diagrams/controller_study.yaml and examples/controller_study.py: the controller variants beyond
the paper, run by every engine alike, and the study's sweeps (docs/study.md "Controller study")."""

from __future__ import annotations

import importlib.util
import sys

import numpy as np
import pytest

import cosim
from cosim.analysis.metrics import windowed_rms
from cosim.errors import DiagramError
from tests.conftest import DIAGRAMS, ROOT, built_once

STUDY = DIAGRAMS / "controller_study.yaml"
BOUNDED = ["controller.normalise_inputs=true", "controller.bias=true", "controller.Gamma_n=0.2",
           "controller.adaptation=projection", "controller.W_max_tau=0.3", "controller.W_max_n=0.8"]


def study_module():
    spec = importlib.util.spec_from_file_location("controller_study", ROOT / "examples" / "controller_study.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # its dataclasses look their module up
    spec.loader.exec_module(module)
    return module


@pytest.mark.parametrize("variant", [BOUNDED, ["controller.adaptation=sigma_modification", "controller.bias=true"]])
def test_every_engine_runs_the_variants_to_the_same_numbers(variant):
    runs = {engine: cosim.load(STUDY, [*variant, "simulation.t_end=1"]).simulate(engine=engine)
            for engine in ("compiled", "python", "interpreted")}
    assert runs["compiled"].info["engine"] == "compiled" and runs["python"].info["engine"] == "python"
    assert np.array_equal(runs["compiled"].data, runs["interpreted"].data)
    assert np.array_equal(runs["python"].data, runs["interpreted"].data)


def test_projection_holds_the_weights_on_their_bound():
    result = cosim.load(STUDY, [*BOUNDED, "simulation.t_end=40"]).simulate()
    W = result["controller.W_norm"]
    # into the band (from 0.3 / sqrt(1.1) = 0.286 on) and up to the bound, past it only by what one
    # RK4 step adds (measured: 0.29996, and 0.8 + 2.1e-7 relative)
    assert 0.299 < W[:, 0].max() <= 0.3 * (1 + 1e-6) and 0.799 < W[:, 1].max() <= 0.8 * (1 + 1e-6)
    free = cosim.load(STUDY, [*BOUNDED[:4], "simulation.t_end=40"]).simulate()["controller.W_norm"]
    assert free[:, 0].max() > 0.35 and free[:, 1].max() > 0.9  # without the bound they go further


def test_the_studys_variant_learns_where_the_papers_controller_does_not():
    """Seed 0 at the paper's surface over three cycles (the study: 18 of 20 draws, README)."""
    cycles = [(5.0, 17.0), (19.0, 31.0), (33.0, 45.0)]
    study = study_module()
    best = next(c for c in study.CONTROLLERS if c.name == "best")
    rms = {name: windowed_rms(r.time, r["controller.e"], cycles) for name, r in (
        ("paper", cosim.load(STUDY, ["simulation.t_end=45"]).simulate()),
        ("best", cosim.load(STUDY, [*best.overrides, "simulation.t_end=45"]).simulate()))}
    assert rms["paper"][2, 0] > 0.9 * rms["paper"][0, 0]  # measured 5.47 vs 3.82 mm
    assert rms["best"][2, 0] < 0.5 * rms["best"][0, 0]  # measured 1.19 vs 3.34 mm (median of 20)
    assert np.all(rms["best"][:, 1] < rms["paper"][:, 1])  # and the force error is smaller in each cycle


def test_the_best_variant_runs_the_whole_study_where_a_joint_and_the_end_point_come_to_rest_together():
    """Before: it stopped at 46.1565 s ("algebraic loop ... has no unique solution"). Joint 1 had
    come to rest there, and with it the end point's velocity, while its acceleration still went
    the way it slid; the end point tried the other way, which disagreed, and stuck, where the
    controller's -lam cancels any holding force. Now it goes back the way it slid."""
    best = next(c for c in study_module().CONTROLLERS if c.name == "best")
    result = cosim.load(STUDY, best.overrides).simulate()
    assert result.status == "completed" and result.time[-1] == 145.0, result.message
    steps = {(row[3][2], row[4][2]) for row in result.info["event_log"] if row[1] == "surface"}
    assert (3.0, 4.0) in steps and (4.0, 5.0) in steps  # a reversal disagreed, back the way it slid agreed


def test_where_the_controller_cancels_lam_the_end_point_from_rest_slides_the_way_it_moves_and_never_sticks():
    """One of the 11 paper/best cases that stopped on cd543a6 at 144.901 s ("algebraic loop ...
    has no unique solution"): the end point, at rest while both joints were stuck, took a direction
    where a joint was released (its net torque zero: the acceleration a rounding residue), moved the
    other way, and stuck at the next joint event, where the controller's -lam cancels any holding
    force. Now, at 144.9015 s, the master does not take the stuck mode (its loop singular; without
    that rule, in the C runtime this runs, it stops there still) and the end point, moving the other
    way, slides that way."""
    best = next(c for c in study_module().CONTROLLERS if c.name == "best")
    result = cosim.load(STUDY, [*best.overrides, "Ke=1333", "mu=0.04", "controller.seed=11"]).simulate()
    assert result.status == "completed" and result.time[-1] == 145.0, result.message
    surface = [row for row in result.info["event_log"] if row[1] == "surface"]
    assert any(row[3][2] == 6.0 for row in surface)  # directions from rest were tried
    assert not any(row[4][1:] == (0.0, 0.0) for row in surface)  # never stuck: its loop would be singular


def test_the_study_sweeps_each_controller_over_its_cases():
    study = study_module()
    specs = {c.name: study.sweep_spec(c) for c in study.CONTROLLERS}
    assert {name: len(spec.cases()) for name, spec in specs.items()} == {
        "paper": 180, "pd_only": 9, "model_based": 9, "normalised": 20, "normalised_bias": 20,
        "normalised_fast_force": 20, "sigma_modification": 20, "best": 180, "best_fast_tau": 20}
    assert "max_W_tau" not in specs["model_based"].metrics and "max_W_tau" in specs["best"].metrics
    for spec in specs.values():
        assert spec.check() == len(spec.cases())  # every override and metric fits its diagram


def test_a_block_type_is_swapped_from_the_command_line_and_a_stale_parameter_is_named():
    swapped = cosim.load(STUDY, ["controller.type=ModelBasedForcePositionController", "controller.Ke=${Ke}", "Ke=900"])
    assert type(swapped.blocks["controller"]).__name__ == "ModelBasedForcePositionController"
    assert swapped.blocks["controller"].params.Ke == 900 == swapped.blocks["surface"].params.Ke
    with pytest.raises(DiagramError, match="block 'controller' .ModelBasedForcePositionController. has no parameter "
                                           "'seed'"):
        cosim.load(DIAGRAMS / "gierlak2019.yaml", ["controller.type=ModelBasedForcePositionController"])


@pytest.fixture(scope="module")
def controller_fmu(tmp_path_factory):
    """The study's controller (normalised, bias, projection) exported alone, once for the session
    (its export takes 40 s: one worker builds it, the other waits for it)."""
    return built_once(tmp_path_factory, "study_controller.fmu",
                      lambda path: cosim.export_fmu(cosim.load(STUDY, BOUNDED), ["controller"], path))


def test_the_variants_export_as_an_fmu_that_runs_as_the_native_block(controller_fmu):
    """The controller alone (normalised, bias, projection) as a model-exchange FMU in the loop."""
    fmu = controller_fmu
    native = cosim.load(STUDY, [*BOUNDED, "simulation.t_end=3"]).simulate()
    swapped = ["simulation.t_end=3", "controller.type=fmu", f"controller.path={fmu}", "controller.interface=me"]
    with cosim.load(STUDY, swapped) as diagram:
        result = diagram.simulate()
    assert result.status == "completed"  # measured: 8e-16 m, 4e-13 (|W|), 1.1e-12 N
    assert np.abs(result["arm.c"] - native["arm.c"]).max() < 1e-12
    assert np.abs(result["controller.W_norm"] - native["controller.W_norm"]).max() < 1e-10
    assert np.abs(result["surface.F_n"] - native["surface.F_n"]).max() < 1e-9


def test_the_exported_variants_run_under_fmpys_cvode_defaults_and_stop_on_the_projection_bound(controller_fmu):
    """The controller FMU alone, inputs held (q at the start, a 1 cm and a 1 N error): dW is then
    constant, so each W grows straight out (0.0035/s for W_tau: 3.5 by 20 s unbounded) into the
    projection's band and settles on abs(W) = W_max. fmpy's model-exchange defaults (CVode) against
    scipy's LSODA on the block's own equations: measured within 6.9e-3 W_max throughout, 1.5e-3 at
    the end (CVode's default tolerance; LSODA at rtol 1e-10 ends on W_max to 1e-6)."""
    import fmpy
    from scipy.integrate import solve_ivp

    diagram = cosim.load(STUDY, BOUNDED)
    fmu = controller_fmu
    held = {"q[1]": np.pi / 3, "q[2]": -np.pi / 3, "c[1]": 0.22, "c_d": 0.23, "F_n": -9.0, "lam[2]": -9.0,
            "F_d": -10.0}
    run = fmpy.simulate_fmu(str(fmu), fmi_type="ModelExchange", stop_time=20.0, start_values=held,
                            output=["W_norm[1]", "W_norm[2]"])
    block = diagram.blocks["controller"]
    order = {"q": ["q[1]", "q[2]"], "dq": [None, None], "c": ["c[1]", None], "dc": [None, None], "F_n": ["F_n"],
             "dF_n": [None], "lam": [None, "lam[2]"], "c_d": ["c_d"], "dc_d": [None], "ddc_d": [None],
             "F_d": ["F_d"], "dF_d": [None], "ddF_d": [None]}
    u = tuple(np.array([held.get(k, 0.0) if k else 0.0 for k in keys]) for keys in order.values())
    exact = solve_ivp(lambda t, x: block.derivatives(t, x, u), (0.0, 20.0), np.zeros(30), method="LSODA",
                      rtol=1e-10, atol=1e-12, dense_output=True)
    for k, (bound, part) in enumerate(((0.3, slice(0, 15)), (0.8, slice(15, 30)))):
        native = np.linalg.norm(exact.sol(run["time"])[part], axis=0)
        assert native[-1] == pytest.approx(bound, rel=1e-6) and native[1] < 0.9 * bound  # from 0, at 0.02 s
        fmpy_norm = run[f"W_norm[{k + 1}]"]
        assert np.max(np.abs(fmpy_norm - native)) < 1e-2 * bound
        assert fmpy_norm[-1] == pytest.approx(bound, rel=3e-3)
