diagram: gierlak2019
description: >
  Gierlak (2019), "Position/force control of manipulator in contact with flexible environment",
  numerical example: a 2-link planar arm presses on and slides along a flexible surface (y = 0),
  driven by a task-space neural-network position/force controller. Tables 1-3 as printed; every
  choice where the paper is ambiguous is a parameter named in README "Reproducing Gierlak's example".
blocks:
  arm:
    type: TwoLinkPlanarArm            # Table 1; q0 = [pi/3, -pi/3] puts the end point at (0.22, 0)
  surface:
    type: FlexibleSurface
    params: {Ke: 1333.0, mu: 0.04, contact: bilateral, force_on_arm: literal}
  motion:
    type: SigmoidMotionProfile        # eq. (42), Table 3
    params: {c0: 0.22, v_max: 0.03, w: 5.0, segments: [[5, 10, 12, 17], [19, 24, 26, 31], [33, 38, 40, 45]]}
  force:
    type: SigmoidForceProfile         # eq. (43), Table 3 as printed
    params: {F_max: -10.0, w: 5.0, windows: [[3, 16], [3, 28], [3, 3]]}
  controller:
    type: NeuralForcePositionController   # Table 2; continuous, as the paper's analysis
    params: {seed: 0}
  desired_depth:                      # for the path figure: c_n,d = F_d / Ke
    type: Gain
    params: {k: 7.501875468867217e-04}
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
  - [force.F_d, desired_depth.u]
simulation:
  t_end: 50.0
  step: 0.001
  solver: rk4
figures:
  fig3_path.png:
    title: "Fig. 3: control purposes"
    columns: 3
    panels:
      - title: "a) motion path"
        x: [motion.c_d, "arm.c[0]"]
        y: [desired_depth.y, "arm.c[1]"]
        labels: [desired, actual]
        xlabel: "c_tau [m]"
        ylabel: "c_n [m]"
      - title: "b) displacement on the tangent direction"
        y: [motion.c_d, "arm.c[0]"]
        labels: [desired c_tau_d, actual c_tau]
        ylabel: "c_tau [m]"
      - {title: "c) pressure force", y: [force.F_d, surface.F_n], labels: [desired F_d, actual F_n], ylabel: "F_n [N]"}
  fig4_controls.png:
    title: "Fig. 4: control signals (task space: [tangent, normal])"
    columns: 2
    panels:
      - {title: "a) total control U", y: [controller.U], labels: [U_tau, U_n]}
      - {title: "b) PD control K_D s", y: [controller.U_pd], labels: [tau, n]}
      - {title: "c) compensative control f_hat", y: [controller.U_nn], labels: [tau, n]}
      - {title: "d) robust control -r", y: [controller.U_robust], labels: [tau, n]}
      - {title: "e) interaction compensation -lam", y: [controller.U_lambda], labels: ["-F_tau (friction)", "-F_n (normal)"]}
      - {title: "f) joint torques u = J^T U", y: [controller.u], labels: [u1, u2]}
  fig5_errors.png:
    title: "Fig. 5: tracking errors"
    columns: 2
    panels:
      - title: "a) position error on the tangent direction"
        y: ["controller.e[0]"]
        labels: [c_tau_d - c_tau]
        ylabel: "error [m]"
      - {title: "b) pressure force error", y: ["controller.e[1]"], labels: [F_d - F_n], ylabel: "error [N]"}
