diagram: sampled_pi_motor
description: >
  A DC motor speed loop: continuous plant 1/(0.5 s + 1) [rad/s per V], a PI controller sampled
  every 10 ms behind a zero-order hold, a speed reference step of 1 rad/s at t = 0.1 s.
blocks:
  reference:
    type: Step
    params: {t_step: 0.1, final: 1.0}
  error:
    type: Sum
    params: {signs: "+-"}
  sampler:
    type: ZeroOrderHold
    params: {period: 0.01}
  controller:
    type: TransferFunction
    sample_time: 0.01          # the PI law run as a digital controller (forward Euler)
    params: {num: [2.0, 8.0], den: [1.0, 0.0]}
  motor:
    type: TransferFunction
    params: {num: [1.0], den: [0.5, 1.0]}
connections:
  - [reference.y, error.u1]
  - [motor.y, error.u2]
  - [error.y, sampler.u]
  - [sampler.y, controller.u]
  - [controller.y, motor.u]
simulation:
  t_end: 3.0
  step: 0.001
  solver: rk4
