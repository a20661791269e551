"""The one description of a communication step every engine executes."""

from __future__ import annotations

import cosim
from cosim.core.diagram import Simulation
from cosim.engines.step import Timing, plan_step
from tests.conftest import DIAGRAMS

MIXED = """
diagram: mixed
blocks:
  reference: {type: Step, params: {t_step: 0.1}}
  offset: {type: Constant, params: {value: 0.5}}
  error: {type: Sum, params: {signs: "+-+"}}
  sampler: {type: ZeroOrderHold, params: {period: 0.01}}
  controller: {type: TransferFunction, sample_time: 0.01, params: {num: [2.0, 8.0], den: [1.0, 0.0]}}
  motor: {type: TransferFunction, params: {num: [1.0], den: [0.5, 1.0]}}
  speed_view: {type: Gain, params: {k: 2.0}}
connections:
  - [reference.y, error.u1]
  - [motor.y, error.u2]
  - [offset.y, error.u3]
  - [error.y, sampler.u]
  - [sampler.y, controller.u]
  - [controller.y, motor.u]
  - [motor.y, speed_view.u]
simulation: {t_end: 0.05, step: 0.002, record_every: 4}
"""


def timings(plan) -> dict[str, Timing]:
    return {t.name: t for t in plan.outputs}


def test_each_sample_time_has_its_timing():
    diagram = cosim.load_text(MIXED)
    t = timings(plan_step(diagram, diagram.simulation))
    assert t["motor"] == Timing("motor", 1, continuous=True, at_stages=True)
    assert t["reference"] == Timing("reference", 1, continuous=False)  # fixed in minor step: held at stages
    assert t["offset"].every == 0  # constant: once before the run
    assert t["sampler"].every == t["controller"].every == 5  # 0.01 s / 0.002 s
    assert t["error"].continuous and not t["error"].at_stages  # feeds only the held sampler
    assert t["speed_view"].continuous and not t["speed_view"].at_stages  # feeds nothing


def test_only_held_blocks_with_states_update_and_only_continuous_states_integrate():
    diagram = cosim.load_text(MIXED)
    plan = plan_step(diagram, diagram.simulation)
    assert [u.name for u in plan.updates] == ["controller"]  # the ZOH has no state
    assert plan.continuous == ("motor", "error", "speed_view")  # evaluation order: motor has no feedthrough
    assert [m.name for m in plan.minor] == ["motor"]


def test_a_continuous_block_feeding_a_continuous_state_is_evaluated_at_every_stage():
    diagram = cosim.load(DIAGRAMS / "gierlak2019.yaml")
    t = timings(plan_step(diagram, diagram.simulation))
    assert all(t[name].at_stages for name in ("arm", "surface", "motion", "force", "controller"))
    assert not t["desired_depth"].at_stages  # drawn in Fig. 3 only
    sampled = cosim.load(DIAGRAMS / "gierlak2019.yaml", ["controller.sample_time=0.001"])
    t = timings(plan_step(sampled, sampled.simulation))
    assert t["arm"].at_stages and t["surface"].at_stages
    assert not t["motion"].at_stages and not t["force"].at_stages  # read by the sampled controller only


def test_stages_come_from_the_tableau():
    diagram = cosim.load_text(MIXED)
    rk4 = plan_step(diagram, diagram.simulation)
    assert [(s.c, s.increments) for s in rk4.stages] == [(0.0, ()), (0.5, ((0, 0.5),)), (0.5, ((1, 0.5),)),
                                                         (1.0, ((2, 1.0),))]
    assert rk4.weights == (1 / 6, 1 / 3, 1 / 3, 1 / 6)
    heun = plan_step(diagram, Simulation(t_end=0.05, step=0.002, solver="heun"))
    assert [(s.c, s.increments) for s in heun.stages] == [(0.0, ()), (1.0, ((0, 1.0),))]


def test_recorded_points_are_every_kth_and_the_last():
    diagram = cosim.load_text(MIXED)
    plan = plan_step(diagram, diagram.simulation)
    assert plan.steps == 25
    assert plan.recorded_points() == [0, 4, 8, 12, 16, 20, 24, 25]
    assert [k for k in range(26) if plan.recorded(k)] == plan.recorded_points()
