diagram: stick_slip
description: >
  The arm on the flexible surface (force_on_arm: reaction) driven by two sine torques, 0.3 N m at
  1 Hz and 0.2 N m at 1.5 Hz: both joints reverse and stick, the end point sticks to the surface
  and slides again. Exact friction located as events (README "Friction and contact as events");
  the benchmark of RK4's convergence with it.
blocks:
  arm: {type: TwoLinkPlanarArm, params: {tip_dynamics: true}}
  surface: {type: FlexibleSurface, params: {force_on_arm: reaction, stiction: true}}
  tau1: {type: Sine, params: {amplitude: 0.3, frequency_hz: 1.0}}
  tau2: {type: Sine, params: {amplitude: 0.2, frequency_hz: 1.5}}
  torque: {type: Mux, params: {sizes: [1, 1]}}
connections:
  - [tau1.y, torque.u1]
  - [tau2.y, torque.u2]
  - [torque.y, arm.u]
  - [surface.lam, arm.lam]
  - [arm.c, surface.c]
  - [arm.dc, surface.dc]
  - [arm.ddc_free, surface.ddc_free]
  - [arm.mobility, surface.mobility]
simulation: {t_end: 3.0, step: 0.001, solver: rk4}
