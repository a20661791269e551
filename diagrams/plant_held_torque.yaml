diagram: plant_held_torque
description: >
  The paper's plant alone: the arm pressing on the flexible surface (Tables 1 and 2 of Gierlak), the
  joint torques held constant, as a co-simulation master or a digital controller holds them between
  steps. The end point's and the joints' dry friction stick and slip at located events (Filippov's
  solution of eq. (34)'s sgn); the arm's ddc_free and mobility reach the surface without being
  written here (FlexibleSurface's inputs follow its dc). The torque grid of issue #25 sweeps u1, u2.
parameters:
  u1: 0.0                      # N.m, joint 1
  u2: 0.0                      # N.m, joint 2
  force_on_arm: literal        # literal eq. (34) (the paper) or reaction
blocks:
  arm: {type: TwoLinkPlanarArm}
  surface: {type: FlexibleSurface, params: {force_on_arm: "${force_on_arm}"}}
  torque: {type: Constant, params: {value: ["${u1}", "${u2}"]}}
connections:
  - [torque.y, arm.u]
  - [surface.lam, arm.lam]
  - [arm.c, surface.c]
  - [arm.dc, surface.dc]
simulation: {t_end: 10.0, step: 0.001}
