diagram: spring_mass_integrators
description: >
  The mass-spring-damper of spring_mass.yaml built from Integrators, Gains and a Sum in a
  feedback loop: m x'' = F - k x - d x'.
parameters:
  k: 40.0
  d: 0.4
blocks:
  force:
    type: Step
    params: {t_step: 1.0, final: 2.0}
  forces:
    type: Sum
    params: {signs: "+--"}
  velocity:
    type: Integrator
    params: {x0: 0.0}
  position:
    type: Integrator
    params: {x0: 0.1}
  spring:
    type: Gain
    params: {k: "${k}"}
  damper:
    type: Gain
    params: {k: "${d}"}
connections:
  - [force.y, forces.u1]
  - [spring.y, forces.u2]
  - [damper.y, forces.u3]
  - [forces.y, velocity.u]
  - [velocity.y, position.u]
  - [position.y, spring.u]
  - [velocity.y, damper.u]
simulation:
  t_end: 10.0
  step: 0.001
record: [position.y, velocity.y]
