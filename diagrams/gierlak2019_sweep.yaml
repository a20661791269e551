# The paper's scenario swept over the surface stiffness and the controller's random input
# weights: 3 x 10 = 30 cases.
#   cosim sweep diagrams/gierlak2019_sweep.yaml --out results/gierlak2019_sweep
# writes cases.csv (one row per case: Ke, seed, status, wall time, the metrics below) and
# summary.png. The metrics are the paper's per-phase RMS errors: position error e[0] (m) and
# force error e[1] (N) over the three sliding cycles (README "Reproducing Gierlak's example").
sweep:
  diagram: gierlak2019.yaml
  grid:
    surface.Ke: [800, 1333, 2000]     # N/m; Table 1 has 1333
    controller.seed: "0:10"
metrics:
  position_rms_cycle_1: {rms: "controller.e[0]", window: [5, 17]}
  position_rms_cycle_2: {rms: "controller.e[0]", window: [19, 31]}
  position_rms_cycle_3: {rms: "controller.e[0]", window: [33, 45]}
  force_rms_cycle_1: {rms: "controller.e[1]", window: [5, 17]}
  force_rms_cycle_2: {rms: "controller.e[1]", window: [19, 31]}
  force_rms_cycle_3: {rms: "controller.e[1]", window: [33, 45]}
  max_normal_force: {max_abs: surface.F_n}
