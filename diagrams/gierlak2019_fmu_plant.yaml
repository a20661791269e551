diagram: gierlak2019_fmu_plant
description: >
  diagrams/gierlak2019.yaml with the plant (arm + surface) replaced by the FMU exported from it.
  Produce the FMU first (README "FMU export"):
    cosim export-fmu diagrams/gierlak2019.yaml --blocks arm,surface -o results/gierlak2019_plant.fmu
  Model exchange by default (the master integrates the plant's states with everything else and
  solves the loop plant.lam -> controller -> plant.u at every point); --set plant.interface=cs
  steps it as a co-simulation unit instead, coupled as co-simulation masters do: the controller
  reads the contact force as the last doStep left it (direct_feedthrough: false). Solved at each
  t_k instead, that loop has no solution while the end point sticks inside a step: the controller
  cancels the measured force (U_lambda = -lam, eq. (15)), so the torque it sends takes away the
  very holding force it reads.
blocks:
  plant:
    type: fmu
    path: ../results/gierlak2019_plant.fmu
    interface: me
    direct_feedthrough: false  # co-simulation only (see above); no effect on model exchange
  motion:
    type: SigmoidMotionProfile
    params: {c0: 0.22, v_max: 0.03, w: 5.0, segments: [[5, 10, 12, 17], [19, 24, 26, 31], [33, 38, 40, 45]]}
  force:
    type: SigmoidForceProfile
    params: {F_max: -10.0, w: 5.0, windows: [[3, 16], [3, 28], [3, 3]]}
  controller:
    type: NeuralForcePositionController
    params: {seed: 0}
connections:
  - [controller.u, plant.u]
  - [plant.q, controller.q]
  - [plant.dq, controller.dq]
  - [plant.c, controller.c]
  - [plant.dc, controller.dc]
  - [plant.F_n, controller.F_n]
  - [plant.dF_n, controller.dF_n]
  - [plant.lam, controller.lam]
  - [motion.c_d, controller.c_d]
  - [motion.dc_d, controller.dc_d]
  - [motion.ddc_d, controller.ddc_d]
  - [force.F_d, controller.F_d]
  - [force.dF_d, controller.dF_d]
  - [force.ddF_d, controller.ddF_d]
simulation:
  t_end: 50.0
  step: 0.001
  solver: rk4
figures:
  fig5_errors.png:
    title: "Fig. 5 with the FMU plant: tracking errors"
    columns: 2
    panels:
      - title: "a) position error on the tangent direction"
        y: ["controller.e[0]"]
        labels: [c_tau_d - c_tau]
        ylabel: "error [m]"
      - {title: "b) pressure force error", y: ["controller.e[1]"], labels: [F_d - F_n], ylabel: "error [N]"}
