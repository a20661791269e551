diagram: controller_study
description: >
  The controller study's scenario (README "Controller study"): Gierlak's arm and surface, the
  motion cycle of Table 3 repeated ten times (one every 14 s), the normal force held at
  F_max = -10 N from 3 s on (Table 3 as printed changes it per cycle and ends it at 28 s, so its
  cycles are not the same task twice). Ke and mu are diagram parameters, so a sweep varies the
  surface and the model-based controller's model of it together.
parameters:
  Ke: 1333.0                          # N/m, Table 1
  mu: 0.04                            # Table 1
blocks:
  arm:
    type: TwoLinkPlanarArm            # Table 1
  surface:
    type: FlexibleSurface
    params: {Ke: "${Ke}", mu: "${mu}", contact: bilateral, force_on_arm: literal}
  motion:
    type: SigmoidMotionProfile        # eq. (42), Table 3's cycle every 14 s
    params:
      c0: 0.22
      v_max: 0.03
      w: 5.0
      segments: [[5, 10, 12, 17], [19, 24, 26, 31], [33, 38, 40, 45], [47, 52, 54, 59], [61, 66, 68, 73], [75, 80, 82, 87], [89, 94, 96, 101], [103, 108, 110, 115], [117, 122, 124, 129], [131, 136, 138, 143]]
  force:
    type: SigmoidForceProfile         # eq. (43): -10 N from 3 s to the end
    params: {F_max: -10.0, w: 5.0, windows: [[3, 160]]}
  controller:
    type: NeuralForcePositionController   # Table 2; the study's variants are its parameters
connections:
  - [controller.u, arm.u]
  - [surface.lam, arm.lam]
  - [arm.c, surface.c]
  - [arm.dc, surface.dc]
  - [arm.q, controller.q]
  - [arm.dq, controller.dq]
  - [arm.c, controller.c]
  - [arm.dc, controller.dc]
  - [surface.F_n, controller.F_n]
  - [surface.dF_n, controller.dF_n]
  - [surface.lam, controller.lam]
  - [motion.c_d, controller.c_d]
  - [motion.dc_d, controller.dc_d]
  - [motion.ddc_d, controller.ddc_d]
  - [force.F_d, controller.F_d]
  - [force.dF_d, controller.dF_d]
  - [force.ddF_d, controller.ddF_d]
simulation:
  t_end: 145.0
  step: 0.001
  solver: rk4
