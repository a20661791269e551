"""Exported plants declare their switches as event indicators; other tools' variable-step
solvers run them with their defaults (fmpy: CVode, the FMU's tolerance)."""

from __future__ import annotations

import fmpy
import numpy as np
import pytest
from fmpy import read_model_description

import cosim
from fmu.exporting.export import export_fmu
from tests.fmu.exporting.test_export import PLANT_ALONE, after_events

TORQUE = {"u[1]": 0.06, "u[2]": 0.035}


def plant(force: str, t_end: float = 10.0):
    return cosim.load_text(PLANT_ALONE.replace("FORCE", force).replace("t_end: 5.0", f"t_end: {t_end}"))


@pytest.mark.parametrize("force, indicators", [("literal", 7), ("reaction", 7)])
def test_the_plant_declares_the_joints_and_the_surface_switches(tmp_path, force, indicators):
    """dq1, dq2 (or the stuck joints' torques), each joint's velocity leaving the dead band after it
    slid on from rest, sgn F_n (the stick limit needs |F_n| with either
    sign convention), the end point's tangential switch (velocity, holding force, ...) and its
    direction from rest leaving the dead band the other way."""
    fmu2 = export_fmu(plant(force), ["arm", "surface"], tmp_path / "plant2.fmu")
    fmu3 = export_fmu(plant(force), ["arm", "surface"], tmp_path / "plant3.fmu", fmi_version=3)
    md2, md3 = read_model_description(str(fmu2)), read_model_description(str(fmu3))
    assert md2.numberOfEventIndicators == indicators
    assert len(md3.eventIndicators) == indicators
    assert float(md2.defaultExperiment.tolerance) == 1e-10
    modes = [v.name for v in md2.modelVariables if v.variability == "discrete"]
    assert modes == ["arm.m1", "arm.m2", "arm.m1_from_rest", "arm.m2_from_rest",
                     "surface.m_normal", "surface.m_friction", "surface.m_start"]


@pytest.mark.parametrize("force, bound", [("literal", 1e-6), ("reaction", 1e-9)])
def test_fmpy_cvode_runs_the_exported_plant_10_s_with_its_defaults_and_agrees_with_the_native_run(
        tmp_path, force, bound):
    """Measured: 4.7e-7 m (literal: an unstable plant, 560 friction events), 7e-11 m (reaction)
    against the native run at 0.25 ms (whose own error there is 2e-8 m)."""
    fmu = export_fmu(plant(force), ["arm", "surface"], tmp_path / "plant.fmu")
    native = plant(force).simulate(step=2.5e-4)
    assert native.info["events"] >= 3
    me = fmpy.simulate_fmu(str(fmu), fmi_type="ModelExchange", stop_time=10.0, start_values=TORQUE,
                           output=["c[1]", "c[2]"], output_interval=0.001)  # the solver: fmpy's defaults
    times = native.time[::4]
    c = np.column_stack([after_events(me, name, times) for name in ("c[1]", "c[2]")])
    assert np.max(np.abs(c - native["arm.c"][::4])) <= bound
    cs = fmpy.simulate_fmu(str(fmu), fmi_type="CoSimulation", stop_time=10.0, output_interval=0.001,
                           start_values=TORQUE, output=["c[1]", "c[2]"])
    c = np.column_stack([np.interp(times, cs["time"], cs[name]) for name in ("c[1]", "c[2]")])
    assert np.max(np.abs(c - native["arm.c"][::4])) <= 10 * bound


HELD_SINES = """
diagram: plant_held_sines
blocks:
  arm: {type: TwoLinkPlanarArm}
  surface: {type: FlexibleSurface, params: {force_on_arm: literal}}
  tau1: {type: Sine, params: {amplitude: 0.3, frequency_hz: 1.0}}
  tau2: {type: Sine, params: {amplitude: 0.2, frequency_hz: 1.5}}
  torque: {type: Mux}
  held: {type: ZeroOrderHold, params: {period: 0.001}}
connections:
  - [tau1.y, torque.u1]
  - [tau2.y, torque.u2]
  - [torque.y, held.u]
  - [held.y, arm.u]
  - [surface.lam, arm.lam]
  - [arm.c, surface.c]
  - [arm.dc, surface.dc]
simulation: {t_end: 10.0, step: 0.001}
"""


def held_sines_table(t_end: float = 10.0) -> np.ndarray:
    """The sine torques held over 1 ms as fmpy's input table: a step at each t_k."""
    tk = np.arange(int(round(t_end / 1e-3)) + 1) * 1e-3
    u = np.column_stack([0.3 * np.sin(2 * np.pi * tk), 0.2 * np.sin(2 * np.pi * 1.5 * tk)])
    rows = [row for k, t in enumerate(tk) for row in ([(t, *u[k - 1])] if k else []) + [(t, *u[k])]]
    return np.array(rows, dtype=[("time", float), ("u[1]", float), ("u[2]", float)])


def both_joints_reverse_and_stick(log) -> bool:
    arm_modes = [row[4] for row in log if row[1] == "arm"]
    return (all(any(m[j] == 0 for m in arm_modes[1:]) for j in (0, 1))
            and all(any(m[j] == -1 for m in arm_modes) and any(m[j] == 1 for m in arm_modes) for j in (0, 1)))


def fmpy_errors_under_held_sines(fmu, native) -> tuple[float, float]:
    """Max |c - native c| (m) of fmpy's model exchange (CVode, its defaults) and co-simulation
    over the native run's span of the held sine torques, at its 1 ms points."""
    times, errors, t_end = native.time[::4], [], float(native.time[-1])
    for kind in ("ModelExchange", "CoSimulation"):
        run = fmpy.simulate_fmu(str(fmu), fmi_type=kind, stop_time=t_end, input=held_sines_table(t_end),
                                output=["c[1]", "c[2]"], output_interval=0.001)
        # model exchange reports both sides of an event at its time: the value after it
        c = [after_events(run, n, times) if kind == "ModelExchange" else np.interp(times, run["time"], run[n])
             for n in ("c[1]", "c[2]")]
        errors.append(float(np.max(np.abs(np.column_stack(c) - native["arm.c"][::4]))))
    return errors[0], errors[1]


def test_fmpy_cvode_follows_a_torque_profile_that_reverses_and_sticks_both_joints(tmp_path):
    """The sine torques held over 1 ms (as fmpy's input table with a step at each t_k gives
    them to the FMU), 5 s of them: both joints reversing and sticking (572 friction events in
    10 s). Measured over 10 s: 6.0e-7 m against the native run at 0.25 ms (whose own error at
    1 ms is 4.7e-6 m); the co-simulation side, its RK4 sub-step 0.25 ms too (``solver_step``),
    6.2e-10 m. (5 s, not 10, keeps the suite under 10 minutes: fmpy restarts CVode at each of
    the table's steps.)"""
    native = cosim.load_text(HELD_SINES).simulate(step=2.5e-4, t_end=5.0)
    assert both_joints_reverse_and_stick(native.info["event_log"])
    fmu = export_fmu(cosim.load_text(HELD_SINES), ["arm", "surface"], tmp_path / "plant.fmu", solver_step=2.5e-4)
    me, cs = fmpy_errors_under_held_sines(fmu, native)
    assert me <= 1e-6 and cs <= 1e-8


HELD_SINES_STICTION = HELD_SINES.replace(
    "arm: {type: TwoLinkPlanarArm}", "arm: {type: TwoLinkPlanarArm, params: {tip_dynamics: true}}").replace(
    "force_on_arm: literal}", "force_on_arm: reaction, stiction: true}").replace(
    "  - [arm.dc, surface.dc]\n",
    "  - [arm.dc, surface.dc]\n  - [arm.ddc_free, surface.ddc_free]\n  - [arm.mobility, surface.mobility]\n")


def test_the_reaction_plant_with_end_point_stiction_follows_the_profile_in_fmpy_cvode_and_cs(tmp_path):
    """The physical plant (reaction force, the end point sticking to the surface: it needs the
    arm's tip dynamics inside the FMU) under the same profile, 5 s of it: both joints reverse and
    stick, the end point sticks (101 events in 10 s). Measured over 10 s against the native run
    at 0.25 ms: fmpy CVode 5.4e-9 m, fmpy co-simulation 2.6e-11 m."""
    native = cosim.load_text(HELD_SINES_STICTION).simulate(step=2.5e-4, t_end=5.0)
    log = native.info["event_log"]
    assert both_joints_reverse_and_stick(log) and any(row[4][-1] == 0 for row in log if row[1] == "surface")
    fmu = export_fmu(cosim.load_text(HELD_SINES_STICTION), ["arm", "surface"], tmp_path / "plant.fmu")
    assert read_model_description(str(fmu)).numberOfEventIndicators == 7
    me, cs = fmpy_errors_under_held_sines(fmu, native)
    assert me <= 1e-7 and cs <= 1e-9
