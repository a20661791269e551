diagram: benchmark_arm_pd
description: >
  The performance benchmark model (issue "Performance"): the 2-link arm in joint space (no
  contact), a joint PD controller with gravity compensation, a sinusoidal joint reference;
  rk4, h = 1 ms, 50 s (50,000 steps). benchmarks/run.py runs it beside hand-written loops.
blocks:
  arm: {type: TwoLinkPlanarArm}
  controller: {type: JointPDGravityController, params: {Kp: 20.0, Kd: 2.0}}
  reference: {type: JointSineReference, params: {amplitude: 0.2, frequency_hz: 0.2}}
connections:
  - [controller.u, arm.u]
  - [arm.q, controller.q]
  - [arm.dq, controller.dq]
  - [reference.q_d, controller.q_d]
  - [reference.dq_d, controller.dq_d]
simulation: {t_end: 50.0, step: 0.001, solver: rk4}
record: [arm.q, arm.dq, controller.u, reference.q_d]
