name: ch7_thermal_nn
description: >
  Seed Ch. 7.5: the once-through boiler of Eq. (7.21) (Ts = 8 s, d0 = 18) behind the actuator
  dead zone + saturation of Eq. (7.22), under the NN controller of Ch. 7.2-7.4: 6 inputs
  (y_d(k..k-2) and e(k..k-2)), 3 hidden nodes, output scaled to (U_min, U_max) = (-10, 10),
  trained on line by the plant-output error with the system direction D(G) = -1 (the plant's
  DC gain is negative). Not given by the seed and chosen here: the learning gains (0.003 each;
  >= 0.03 hunts, >= 0.1 turns bang-bang), initial weights (Uniform(-0.5, 0.5), seed 0), the
  set-point (square wave +-4, period 1000 samples) and the noise seed, and the network's
  inputs, which enter the sigmoids unscaled (yd_range = e_range = [[0, 1]], the block's
  default): Ch. 7 says nothing about scaling the controller's inputs (Ch. 4.3.2 scales the
  predictor's). The choice matters: with y_d and e scaled to (0, 1) (ranges +-4 and +-8,
  a reproduce case) these gains give a loop no better than no control at all. The
  reproduction cases cover dead zone 5 and 7, R = 0 and 0.5, 6 hidden nodes, the scaled
  inputs and the -D(G) run; the PI comparison is ch7_thermal_pi.yaml. "No control" is u = 0,
  whose RMS error is the set-point's own RMS (metric rms_setpoint).
simulation:
  duration: 31992      # 4000 samples
  seed: 1
blocks:
  setpoint: {type: square, amplitude: 4.0, period: 8000.0, sample_time: 8.0}
  nn:
    type: nn_controller
    sample_time: 8.0
    direction: [[-1.0]]
    u_min: -10.0
    u_max: 10.0
    hidden: 3
    taps_yd: 3
    taps_e: 3
    eta: 0.003
    eta1: 0.003
    eta_theta: 0.003
    eta1_theta: 0.003
    seed: 0
  actuator: {type: dead_zone_saturation, dead_zone: 5.0, u_min: -10.0, u_max: 10.0}
  boiler:
    type: armax
    sample_time: 8.0
    a: [1.0, -0.45181, -0.47546]
    b: [-0.04560, -0.00404]
    c: [1.0, -0.35740, -0.03392]
    delay: 18
    noise_variance: 0.0
connections:
  - setpoint.y -> nn.yd
  - boiler.y -> nn.y
  - nn.u -> actuator.u
  - actuator.y -> boiler.u
log: [setpoint.y, boiler.y, nn.u, actuator.y, boiler.noise]
metrics:
  - {name: rmse_y, kind: rmse, signal: boiler.y, reference: setpoint.y}
  - {name: rmse_y_late, kind: rmse, signal: boiler.y, reference: setpoint.y, unit: samples, windows: [[2000, 4000]]}
  - {name: rms_setpoint, kind: rmse, signal: setpoint.y}     # the RMS error of no control (u = 0, R = 0)
  - {name: u_max_abs, kind: max_abs, signal: nn.u}            # the largest command
reproduce:
  experiment: "Ch. 7.5 boiler temperature: NN controller (seed Figs. 7.4-7.8)"
  cases:
    - label: "NN, dead zone 5, R = 0"
      figures:
        - {metric: rmse_y, note: "seed: Fig. 7.4 only"}
        - {metric: rmse_y_late}
        - {state: nn, elements: ["W[", "theta1[", "W1[", "theta2["], measure: settling_sample, band: 0.05, label: "weights settle (sample)", note: "seed: within 150 samples; first sample after which the weights stay within 5 % of their largest distance from their final values"}
    - label: "NN, dead zone 7, R = 0"
      set: {actuator.dead_zone: 7.0}
      figures:
        - {metric: rmse_y, note: "seed: Figs. 7.5-7.6 only"}
        - {metric: rmse_y_late}
    - label: "NN, dead zone 5, R = 0.5"
      set: {boiler.noise_variance: 0.5}
      figures:
        - {metric: rmse_y, note: "seed: Figs. 7.7-7.8 only"}
        - {metric: rmse_y_late}
    - label: "NN, 6 hidden nodes, dead zone 5, R = 0"
      set: {nn.hidden: 6}
      figures:
        - {metric: rmse_y}
        - {metric: rmse_y_late}
    - label: "NN, inputs scaled to (0, 1), dead zone 5, R = 0"
      set: {nn.yd_range: [[-4.0, 4.0]], nn.e_range: [[-8.0, 8.0]]}
      figures:
        - {metric: rmse_y, note: "y_d in (-4, 4) and e in (-8, 8) mapped to (0, 1) by Eq. 4.12"}
        - {metric: rmse_y_late}
        - {metric: u_max_abs, label: "largest abs(u)"}
    - label: "NN with -D(G) (wrong direction)"
      set: {nn.direction: [[1.0]]}
      figures:
        - {metric: rmse_y, note: "seed: diverges at once; here u locks at a rail"}
        - {metric: rms_setpoint, label: "RMS error of no control (u = 0)"}
    - label: "PI (Kp 2.2, KI 0.3), dead zone 5, R = 0"
      diagram: ch7_thermal_pi.yaml
      figures:
        - {metric: rmse_y, note: "seed: Fig. 7.9"}
        - {analysis: spectral_radius, break_at: pi.u, set: {actuator.dead_zone: 0.0, actuator.u_min: -.inf, actuator.u_max: .inf}, label: "spectral radius of the linear loop (no dead zone, no saturation)", note: "linearised at the initial state; > 1: the linear loop is unstable"}
    - label: "PI (Kp 2.2, KI 0.3), dead zone 5, R = 0.5"
      diagram: ch7_thermal_pi.yaml
      set: {boiler.noise_variance: 0.5}
      figures:
        - {metric: rmse_y, note: "seed: Fig. 7.10"}
  claims:
    - claim: "the NN controller tracks better than the PI controller (dead zone 5, R = 0)"
      source: "Sec. 7.5, Figs. 7.4 and 7.9"
      holds_if: [[{case: "NN, dead zone 5, R = 0", figure: rmse_y}, "<", {case: "PI (Kp 2.2, KI 0.3), dead zone 5, R = 0", figure: rmse_y}]]
    - claim: "the NN controller tracks better than the PI controller with process noise (dead zone 5, R = 0.5)"
      source: "Sec. 7.5, Figs. 7.7 and 7.10"
      holds_if: [[{case: "NN, dead zone 5, R = 0.5", figure: rmse_y}, "<", {case: "PI (Kp 2.2, KI 0.3), dead zone 5, R = 0.5", figure: rmse_y}]]
    - claim: "the NN controller also copes with the wider dead zone 7: it tracks better than no control"
      source: "Sec. 7.5, Figs. 7.5-7.6"
      holds_if: [[{case: "NN, dead zone 7, R = 0", figure: rmse_y}, "<", {case: "NN with -D(G) (wrong direction)", figure: "RMS error of no control (u = 0)"}]]
    - claim: "training with -D(G) 'instantly results in the NN's divergence': the loop tracks worse than no control at all"
      source: "Sec. 7.5"
      case: "NN with -D(G) (wrong direction)"
      compares: ["NN with -D(G) (wrong direction)"]
      holds_if: [[rmse_y, ">", "RMS error of no control (u = 0)"]]
    - claim: "adding HIDDEN nodes (6 instead of 3) does not improve the performance"
      expected: fails
      source: "Sec. 7.5, Fig. 7.11"
      holds_if: [[{case: "NN, 6 hidden nodes, dead zone 5, R = 0", figure: rmse_y}, ">=", {case: "NN, dead zone 5, R = 0", figure: rmse_y}]]
      note: "here the 6-node network learns the set-point changes faster in the first half; over samples 2000-4000 the two are close ({{NN, 6 hidden nodes, dead zone 5, R = 0 | rmse_y_late}} vs {{NN, dead zone 5, R = 0 | rmse_y_late}})"
    - claim: "the NN controller tracks better than the PI controller, with its inputs scaled to (0, 1) as Ch. 4.3.2 scales the predictor's"
      expected: fails
      source: "Sec. 7.5; Sec. 4.3.2"
      holds_if: [[{case: "NN, inputs scaled to (0, 1), dead zone 5, R = 0", figure: rmse_y}, "<", {case: "PI (Kp 2.2, KI 0.3), dead zone 5, R = 0", figure: rmse_y}]]
      note: "scaled, the command stays within +-{{NN, inputs scaled to (0, 1), dead zone 5, R = 0 | largest abs(u)}}, hardly beyond the dead zone of 5, so the actuator passes little; the seed does not say whether the controller's inputs are scaled"
    - claim: "the initial weights of the NN are selected randomly, and the NN weights converge within 150 sampling intervals (dead zone 5, R = 0)"
      expected: fails
      source: "Sec. 7.5, Fig. 7.4"
      case: "NN, dead zone 5, R = 0"
      compares: ["NN, dead zone 5, R = 0"]
      holds_if: [["weights settle (sample)", "<=", 150]]
      note: "with the learning gains chosen here (0.003; the seed gives none) the weights keep adapting at every set-point step: they stay within 5 % of their final values only from sample {{weights settle (sample)}} of 4000"
  plots:
    - title: "NN controller, dead zone 5, R = 0"
      seed_figure: "Fig. 7.4"
      cases: ["NN, dead zone 5, R = 0"]
      panels: [[setpoint.y, boiler.y], [nn.u, actuator.y]]
    - title: "PI controller (Kp 2.2, KI 0.3), dead zone 5, R = 0"
      seed_figure: "Fig. 7.9"
      cases: ["PI (Kp 2.2, KI 0.3), dead zone 5, R = 0"]
      panels: [[setpoint.y, boiler.y], [pi.u, actuator.y]]
    - title: "NN controller with process noise, dead zone 5, R = 0.5"
      seed_figure: "Figs. 7.7-7.8"
      cases: ["NN, dead zone 5, R = 0.5"]
      panels: [[setpoint.y, boiler.y], [nn.u, actuator.y]]
    - title: "NN controller trained with -D(G)"
      cases: ["NN with -D(G) (wrong direction)"]
      panels: [[setpoint.y, boiler.y], [nn.u]]
