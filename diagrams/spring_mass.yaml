diagram: spring_mass
description: >
  Mass-spring-damper (m = 1 kg, k = 40 N/m, d = 0.4 N.s/m) as a StateSpace block, released from
  x = 0.1 m and pushed by a force step of 2 N at t = 1 s.
parameters:
  k: 40.0
blocks:
  plant:
    type: StateSpace
    params: {A: [[0, 1], ["-${k}", -0.4]], B: [[0], [1]], C: [[1, 0]], D: [[0]], x0: [0.1, 0]}
  force:
    type: Step
    params: {t_step: 1.0, final: 2.0}
  scale:
    type: Gain
    params: {k: 100.0}
connections:
  - [force.y, plant.u]
  - ["plant.y[0]", scale.u]
simulation:
  t_end: 10.0
  step: 0.001
  solver: rk4
record: [plant.y, scale.y]
