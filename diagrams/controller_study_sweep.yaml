# The controller study (README "Controller study"): every controller over the surface stiffness,
# the friction coefficient and 20 draws of the networks' input weights: 3 x 3 x 20 = 180 cases.
#   cosim sweep diagrams/controller_study_sweep.yaml --out DIR [--set controller.PARAM=VALUE ...]
# runs the paper's controller (or a variant, by --set); examples/controller_study.py runs every
# controller of the study with it and writes docs/controller_study/. The metrics: per-cycle RMS of
# the position error e[0] (m) and the force error e[1] (N) over the ten motion cycles (cycle k:
# 5 + 14 (k - 1) <= t < 17 + 14 (k - 1) s), the largest weight norms, the closest approach to the
# kinematic singularity (|sin(q2 - q1)|), the largest joint torques (N m).
sweep:
  diagram: controller_study.yaml
  grid:
    Ke: [800, 1333, 2000]             # N/m, surface and model (Table 1: 1333)
    mu: [0.02, 0.04, 0.08]            # Table 1: 0.04
    controller.seed: "0:20"
metrics:
  position_rms_cycle_1: {rms: "controller.e[0]", window: [5, 17]}
  position_rms_cycle_2: {rms: "controller.e[0]", window: [19, 31]}
  position_rms_cycle_3: {rms: "controller.e[0]", window: [33, 45]}
  position_rms_cycle_4: {rms: "controller.e[0]", window: [47, 59]}
  position_rms_cycle_5: {rms: "controller.e[0]", window: [61, 73]}
  position_rms_cycle_6: {rms: "controller.e[0]", window: [75, 87]}
  position_rms_cycle_7: {rms: "controller.e[0]", window: [89, 101]}
  position_rms_cycle_8: {rms: "controller.e[0]", window: [103, 115]}
  position_rms_cycle_9: {rms: "controller.e[0]", window: [117, 129]}
  position_rms_cycle_10: {rms: "controller.e[0]", window: [131, 143]}
  force_rms_cycle_1: {rms: "controller.e[1]", window: [5, 17]}
  force_rms_cycle_2: {rms: "controller.e[1]", window: [19, 31]}
  force_rms_cycle_3: {rms: "controller.e[1]", window: [33, 45]}
  force_rms_cycle_4: {rms: "controller.e[1]", window: [47, 59]}
  force_rms_cycle_5: {rms: "controller.e[1]", window: [61, 73]}
  force_rms_cycle_6: {rms: "controller.e[1]", window: [75, 87]}
  force_rms_cycle_7: {rms: "controller.e[1]", window: [89, 101]}
  force_rms_cycle_8: {rms: "controller.e[1]", window: [103, 115]}
  force_rms_cycle_9: {rms: "controller.e[1]", window: [117, 129]}
  force_rms_cycle_10: {rms: "controller.e[1]", window: [131, 143]}
  max_W_tau: {max_abs: "controller.W_norm[0]"}
  max_W_n: {max_abs: "controller.W_norm[1]"}
  min_singularity_margin: {min_abs: controller.singularity_margin}
  max_torque_1: {max_abs: "controller.u[0]"}
  max_torque_2: {max_abs: "controller.u[1]"}
