name: ch4_predictor_robot
description: >
  Seed Ch. 4.5, third experiment: the 2-link arm of Table 3.1 (no servo) driven by sinusoidal
  joint torques, tau_1 = 2.0 sin(2 pi 10 t) and tau_2 = 0.1 sin(2 pi 10 t) (10 Hz, held over
  Ts = 10 ms), swinging under gravity from rest; its joint angles are predicted d = 1..5 steps
  ahead by the neural MIMO predictor of Ch. 4 with ten INPUT nodes tau(k..k-4), q(k-1..k-5),
  five HIDDEN and five OUTPUT nodes. Two predictors run side by side on the same data:
  nn_updating learns throughout (updating mode); nn_trained learns for the first 4000 samples
  and is frozen after them (training-operation mode, the seed's training period). The seed
  shows the outcome only as plots (Figs. 4.6-4.9: training-operation fails after the switch,
  updating works). The metrics are the relative RMS prediction errors of Eq. 4.16-4.17 in %,
  100 e / (y_max - y_min), over samples 0-500, 3500-4000 (before the switch), 4000-4500,
  5000-6000 and 7000-8000 (after it), for q1 and q2 and d = 1 and 5; for scale, hold_* give the
  same measure for the trivial prediction q^(k+d|k) = q(k-1), the newest angle the network
  sees. With these settings the updating network follows the swing largely by its continual
  weight changes rather than by a learned map: frozen at the switch, its output is nearly
  constant, hence the jump of the error. The update rule of Eq. 4.8-4.11 read literally
  (gradient: literal) is a reproduce case.
  Not given by the seed and chosen here: the initial configuration ("as shown in Fig. 3.6",
  which shows no angles): q = (-1.0, 0.0) rad at rest, i.e. link 1 0.57 rad from hanging
  straight down, a swing that stays in q1 in (-2.2, -0.9), q2 in (-0.5, 0.5) (these are the
  scaling ranges of Eq. 4.12; released higher, the double pendulum becomes chaotic and link 2
  turns over, which no fixed range covers); the torque ranges (-2, 2) and (-0.1, 0.1); 80 s
  (8000 samples); the learning gains (all 0.5, as for Eq. 4.48); the initial weights (uniform
  in (-0.5, 0.5), seed 0); RK4 with 1 ms substeps.
simulation:
  duration: 79.99      # 8000 samples of 10 ms
  max_step: 0.001      # RK4 substeps of the arm
  jit: "off"           # a short run: the CasADi VM is faster than compiling C
blocks:
  tau: {type: sine, amplitude: [2.0, 0.1], frequency: 10.0, sample_time: 0.01, unit: "N m"}
  arm: {type: two_link_arm, q0: [-1.0, 0.0], dq0: [0.0, 0.0]}
  nn_updating:
    type: nn_predictor
    sample_time: 0.01
    u_size: 2
    y_size: 2
    u_taps: [0, 1, 2, 3, 4]
    y_taps: [1, 2, 3, 4, 5]
    horizon: 5
    hidden: 5
    hidden_size: 0
    coupling: full
    u_min: [-2.0, -0.1]
    u_max: [2.0, 0.1]
    y_min: [-2.2, -0.5]
    y_max: [-0.9, 0.5]
    eta: 0.5
    eta1: 0.5
    eta_theta: 0.5
    eta1_theta: 0.5
    mode: updating
    gradient: stored
    seed: 0
    init_scale: 0.5
  nn_trained:
    type: nn_predictor
    sample_time: 0.01
    u_size: 2
    y_size: 2
    u_taps: [0, 1, 2, 3, 4]
    y_taps: [1, 2, 3, 4, 5]
    horizon: 5
    hidden: 5
    hidden_size: 0
    coupling: full
    u_min: [-2.0, -0.1]
    u_max: [2.0, 0.1]
    y_min: [-2.2, -0.5]
    y_max: [-0.9, 0.5]
    eta: 0.5
    eta1: 0.5
    eta_theta: 0.5
    eta1_theta: 0.5
    mode: training_operation
    switch_time: 40.0
    gradient: stored
    seed: 0
    init_scale: 0.5
  # relative prediction errors (Eq. 4.16-4.17) in %: 100 e / (y_max - y_min)
  hundred: {type: constant, value: 100.0, size: 10}
  span: {type: constant, value: [1.3, 1.0, 1.3, 1.0, 1.3, 1.0, 1.3, 1.0, 1.3, 1.0]}   # y_max - y_min per element of e
  rel_updating: {type: product, ops: "**/", size: 10}
  rel_trained: {type: product, ops: "**/", size: 10}
  # the trivial prediction q^(k+d|k) = q(k-1): its error is q(k) - q(k-d-1)
  q_old_d1: {type: delay, sample_time: 0.01, n: 2, initial: [-1.0, 0.0]}
  q_old_d5: {type: delay, sample_time: 0.01, n: 6, initial: [-1.0, 0.0]}
  e_hold_d1: {type: sum, signs: "+-", size: 2}
  e_hold_d5: {type: sum, signs: "+-", size: 2}
  hundred2: {type: constant, value: 100.0, size: 2}
  span2: {type: constant, value: [1.3, 1.0]}
  rel_hold_d1: {type: product, ops: "**/", size: 2}
  rel_hold_d5: {type: product, ops: "**/", size: 2}
connections:
  - tau.y -> arm.tau, nn_updating.u, nn_trained.u
  - arm.q -> nn_updating.y, nn_trained.y, q_old_d1.u, q_old_d5.u, e_hold_d1.u1, e_hold_d5.u1
  - nn_updating.e -> rel_updating.u1
  - nn_trained.e -> rel_trained.u1
  - hundred.y -> rel_updating.u2, rel_trained.u2
  - span.y -> rel_updating.u3, rel_trained.u3
  - q_old_d1.y -> e_hold_d1.u2
  - q_old_d5.y -> e_hold_d5.u2
  - e_hold_d1.y -> rel_hold_d1.u1
  - e_hold_d5.y -> rel_hold_d5.u1
  - hundred2.y -> rel_hold_d1.u2, rel_hold_d5.u2
  - span2.y -> rel_hold_d1.u3, rel_hold_d5.u3
log: [tau.y, arm.q, nn_updating.y_hat, nn_trained.y_hat, rel_updating.y, rel_trained.y,
      rel_hold_d1.y, rel_hold_d5.y]
metrics:
  # <predictor>_<joint>_d<steps>: relative RMS prediction error in % over samples
  # 0-500, 3500-4000, 4000-4500, 5000-6000, 7000-8000 (the switch is at 4000)
  - {name: updating_q1_d1, kind: rmse, signal: "rel_updating.y[0]", unit: samples,
     windows: [[0, 500], [3500, 4000], [4000, 4500], [5000, 6000], [7000, 8000]]}
  - {name: updating_q2_d1, kind: rmse, signal: "rel_updating.y[1]", unit: samples,
     windows: [[0, 500], [3500, 4000], [4000, 4500], [5000, 6000], [7000, 8000]]}
  - {name: updating_q1_d5, kind: rmse, signal: "rel_updating.y[8]", unit: samples,
     windows: [[0, 500], [3500, 4000], [4000, 4500], [5000, 6000], [7000, 8000]]}
  - {name: updating_q2_d5, kind: rmse, signal: "rel_updating.y[9]", unit: samples,
     windows: [[0, 500], [3500, 4000], [4000, 4500], [5000, 6000], [7000, 8000]]}
  - {name: trained_q1_d1, kind: rmse, signal: "rel_trained.y[0]", unit: samples,
     windows: [[0, 500], [3500, 4000], [4000, 4500], [5000, 6000], [7000, 8000]]}
  - {name: trained_q2_d1, kind: rmse, signal: "rel_trained.y[1]", unit: samples,
     windows: [[0, 500], [3500, 4000], [4000, 4500], [5000, 6000], [7000, 8000]]}
  - {name: trained_q1_d5, kind: rmse, signal: "rel_trained.y[8]", unit: samples,
     windows: [[0, 500], [3500, 4000], [4000, 4500], [5000, 6000], [7000, 8000]]}
  - {name: trained_q2_d5, kind: rmse, signal: "rel_trained.y[9]", unit: samples,
     windows: [[0, 500], [3500, 4000], [4000, 4500], [5000, 6000], [7000, 8000]]}
  - {name: hold_q1_d1, kind: rmse, signal: "rel_hold_d1.y[0]", unit: samples,
     windows: [[0, 500], [3500, 4000], [4000, 4500], [5000, 6000], [7000, 8000]]}
  - {name: hold_q2_d1, kind: rmse, signal: "rel_hold_d1.y[1]", unit: samples,
     windows: [[0, 500], [3500, 4000], [4000, 4500], [5000, 6000], [7000, 8000]]}
  - {name: hold_q1_d5, kind: rmse, signal: "rel_hold_d5.y[0]", unit: samples,
     windows: [[0, 500], [3500, 4000], [4000, 4500], [5000, 6000], [7000, 8000]]}
  - {name: hold_q2_d5, kind: rmse, signal: "rel_hold_d5.y[1]", unit: samples,
     windows: [[0, 500], [3500, 4000], [4000, 4500], [5000, 6000], [7000, 8000]]}
reproduce:
  experiment: "Ch. 4.5 neural predictor, 2-link arm under sinusoidal torques (seed Figs. 4.6-4.9)"
  cases:
    - label: "updating vs training-operation (switch at 4000 samples), stored gradient"
      figures:
        - {metric: updating_q1_d1, index: 1, label: "updating_q1_d1 [3500-4000]"}
        - {metric: updating_q1_d1, index: 4, label: "updating_q1_d1 [7000-8000]", note: "seed Figs. 4.8-4.9 (updating mode)"}
        - {metric: updating_q1_d5, index: 1, label: "updating_q1_d5 [3500-4000]"}
        - {metric: updating_q1_d5, index: 4, label: "updating_q1_d5 [7000-8000]", note: "seed Figs. 4.8-4.9 (updating mode)"}
        - {metric: updating_q2_d1, index: 1, label: "updating_q2_d1 [3500-4000]"}
        - {metric: updating_q2_d1, index: 4, label: "updating_q2_d1 [7000-8000]", note: "seed Figs. 4.8-4.9 (updating mode)"}
        - {metric: updating_q2_d5, index: 1, label: "updating_q2_d5 [3500-4000]"}
        - {metric: updating_q2_d5, index: 4, label: "updating_q2_d5 [7000-8000]", note: "seed Figs. 4.8-4.9 (updating mode)"}
        - {metric: trained_q1_d1, index: 1, label: "trained_q1_d1 [3500-4000]"}
        - {metric: trained_q1_d1, index: 4, label: "trained_q1_d1 [7000-8000]", note: "seed Figs. 4.6-4.7 (training-operation mode)"}
        - {metric: trained_q1_d5, index: 1, label: "trained_q1_d5 [3500-4000]"}
        - {metric: trained_q1_d5, index: 4, label: "trained_q1_d5 [7000-8000]", note: "seed Figs. 4.6-4.7 (training-operation mode)"}
        - {metric: trained_q2_d1, index: 1, label: "trained_q2_d1 [3500-4000]"}
        - {metric: trained_q2_d1, index: 4, label: "trained_q2_d1 [7000-8000]", note: "seed Figs. 4.6-4.7 (training-operation mode)"}
        - {metric: trained_q2_d5, index: 1, label: "trained_q2_d5 [3500-4000]"}
        - {metric: trained_q2_d5, index: 4, label: "trained_q2_d5 [7000-8000]", note: "seed Figs. 4.6-4.7 (training-operation mode)"}
        - {metric: hold_q1_d1, index: 4, label: "hold_q1_d1 [7000-8000]", note: "trivial q^(k+d|k) = q(k-1), for scale"}
        - {metric: hold_q1_d5, index: 4, label: "hold_q1_d5 [7000-8000]", note: "trivial q^(k+d|k) = q(k-1), for scale"}
        - {metric: hold_q2_d1, index: 4, label: "hold_q2_d1 [7000-8000]", note: "trivial q^(k+d|k) = q(k-1), for scale"}
        - {metric: hold_q2_d5, index: 4, label: "hold_q2_d5 [7000-8000]", note: "trivial q^(k+d|k) = q(k-1), for scale"}
        - {state: nn_updating, elements: ["w["], measure: settling_sample, band: 0.05, label: "updating weights settle (sample)", note: "first sample after which the weights stay within 5 % of their largest distance from their final values"}
    - label: "updating mode, all four learning gains 0.1"
      set: {nn_updating.eta: 0.1, nn_updating.eta1: 0.1, nn_updating.eta_theta: 0.1, nn_updating.eta1_theta: 0.1}
      note: "the gain set behind the claim that no gain of 0.1-5 beats q(k-1) (the default 0.5 is the first case)"
      figures:
        - {metric: updating_q1_d1, index: 4, label: "updating_q1_d1 [7000-8000]"}
        - {metric: updating_q1_d5, index: 4, label: "updating_q1_d5 [7000-8000]"}
        - {metric: updating_q2_d1, index: 4, label: "updating_q2_d1 [7000-8000]"}
        - {metric: updating_q2_d5, index: 4, label: "updating_q2_d5 [7000-8000]"}
    - label: "updating mode, all four learning gains 0.2"
      set: {nn_updating.eta: 0.2, nn_updating.eta1: 0.2, nn_updating.eta_theta: 0.2, nn_updating.eta1_theta: 0.2}
      note: "the gain set behind the claim that no gain of 0.1-5 beats q(k-1) (the default 0.5 is the first case)"
      figures:
        - {metric: updating_q1_d1, index: 4, label: "updating_q1_d1 [7000-8000]"}
        - {metric: updating_q1_d5, index: 4, label: "updating_q1_d5 [7000-8000]"}
        - {metric: updating_q2_d1, index: 4, label: "updating_q2_d1 [7000-8000]"}
        - {metric: updating_q2_d5, index: 4, label: "updating_q2_d5 [7000-8000]"}
    - label: "updating mode, all four learning gains 1"
      set: {nn_updating.eta: 1.0, nn_updating.eta1: 1.0, nn_updating.eta_theta: 1.0, nn_updating.eta1_theta: 1.0}
      note: "the gain set behind the claim that no gain of 0.1-5 beats q(k-1) (the default 0.5 is the first case)"
      figures:
        - {metric: updating_q1_d1, index: 4, label: "updating_q1_d1 [7000-8000]"}
        - {metric: updating_q1_d5, index: 4, label: "updating_q1_d5 [7000-8000]"}
        - {metric: updating_q2_d1, index: 4, label: "updating_q2_d1 [7000-8000]"}
        - {metric: updating_q2_d5, index: 4, label: "updating_q2_d5 [7000-8000]"}
    - label: "updating mode, all four learning gains 2"
      set: {nn_updating.eta: 2.0, nn_updating.eta1: 2.0, nn_updating.eta_theta: 2.0, nn_updating.eta1_theta: 2.0}
      note: "the gain set behind the claim that no gain of 0.1-5 beats q(k-1) (the default 0.5 is the first case)"
      figures:
        - {metric: updating_q1_d1, index: 4, label: "updating_q1_d1 [7000-8000]"}
        - {metric: updating_q1_d5, index: 4, label: "updating_q1_d5 [7000-8000]"}
        - {metric: updating_q2_d1, index: 4, label: "updating_q2_d1 [7000-8000]"}
        - {metric: updating_q2_d5, index: 4, label: "updating_q2_d5 [7000-8000]"}
    - label: "updating mode, all four learning gains 5"
      set: {nn_updating.eta: 5.0, nn_updating.eta1: 5.0, nn_updating.eta_theta: 5.0, nn_updating.eta1_theta: 5.0}
      note: "the gain set behind the claim that no gain of 0.1-5 beats q(k-1) (the default 0.5 is the first case)"
      figures:
        - {metric: updating_q1_d1, index: 4, label: "updating_q1_d1 [7000-8000]"}
        - {metric: updating_q1_d5, index: 4, label: "updating_q1_d5 [7000-8000]"}
        - {metric: updating_q2_d1, index: 4, label: "updating_q2_d1 [7000-8000]"}
        - {metric: updating_q2_d5, index: 4, label: "updating_q2_d5 [7000-8000]"}
    - label: "Eq. 4.8-4.11 read literally (gradient: literal)"
      set: {nn_updating.gradient: literal, nn_trained.gradient: literal}
      figures:
        - {metric: updating_q1_d1, index: 4, label: "updating_q1_d1 [7000-8000]", note: "seed Figs. 4.8-4.9 (updating mode)"}
        - {metric: updating_q1_d5, index: 4, label: "updating_q1_d5 [7000-8000]", note: "seed Figs. 4.8-4.9 (updating mode)"}
        - {metric: updating_q2_d1, index: 4, label: "updating_q2_d1 [7000-8000]", note: "seed Figs. 4.8-4.9 (updating mode)"}
        - {metric: updating_q2_d5, index: 4, label: "updating_q2_d5 [7000-8000]", note: "seed Figs. 4.8-4.9 (updating mode)"}
        - {metric: trained_q1_d1, index: 4, label: "trained_q1_d1 [7000-8000]", note: "seed Figs. 4.6-4.7 (training-operation mode)"}
        - {metric: trained_q1_d5, index: 4, label: "trained_q1_d5 [7000-8000]", note: "seed Figs. 4.6-4.7 (training-operation mode)"}
        - {metric: trained_q2_d1, index: 4, label: "trained_q2_d1 [7000-8000]", note: "seed Figs. 4.6-4.7 (training-operation mode)"}
        - {metric: trained_q2_d5, index: 4, label: "trained_q2_d5 [7000-8000]", note: "seed Figs. 4.6-4.7 (training-operation mode)"}
  claims:
    - claim: "in training-operation mode the prediction fails after the switch: the error with frozen weights exceeds the error at the end of training"
      source: "Sec. 4.5, Figs. 4.6-4.7"
      case: "updating vs training-operation (switch at 4000 samples), stored gradient"
      compares: ["updating vs training-operation (switch at 4000 samples), stored gradient"]
      holds_if:
        - ["trained_q1_d1 [7000-8000]", ">", "trained_q1_d1 [3500-4000]"]
        - ["trained_q1_d5 [7000-8000]", ">", "trained_q1_d5 [3500-4000]"]
        - ["trained_q2_d1 [7000-8000]", ">", "trained_q2_d1 [3500-4000]"]
        - ["trained_q2_d5 [7000-8000]", ">", "trained_q2_d5 [3500-4000]"]
    - claim: "in updating mode the prediction error stays lower after the switch time than in training-operation mode"
      source: "Sec. 4.5, Figs. 4.6-4.9"
      case: "updating vs training-operation (switch at 4000 samples), stored gradient"
      compares: ["updating vs training-operation (switch at 4000 samples), stored gradient"]
      holds_if:
        - ["updating_q1_d1 [7000-8000]", "<", "trained_q1_d1 [7000-8000]"]
        - ["updating_q1_d5 [7000-8000]", "<", "trained_q1_d5 [7000-8000]"]
        - ["updating_q2_d1 [7000-8000]", "<", "trained_q2_d1 [7000-8000]"]
        - ["updating_q2_d5 [7000-8000]", "<", "trained_q2_d5 [7000-8000]"]
    - claim: "in updating mode 'the system-output prediction converges to its true value within 200 sampling intervals': it predicts better than repeating the newest measured angle q(k-1)"
      expected: fails
      source: "Sec. 4.5, Figs. 4.8-4.9"
      case: "updating vs training-operation (switch at 4000 samples), stored gradient"
      compares: ["updating vs training-operation (switch at 4000 samples), stored gradient"]
      holds_if:
        - ["updating_q1_d1 [7000-8000]", "<", "hold_q1_d1 [7000-8000]"]
        - ["updating_q1_d5 [7000-8000]", "<", "hold_q1_d5 [7000-8000]"]
        - ["updating_q2_d1 [7000-8000]", "<", "hold_q2_d1 [7000-8000]"]
        - ["updating_q2_d5 [7000-8000]", "<", "hold_q2_d5 [7000-8000]"]
      note: "the updating network follows the swing by continual weight changes rather than by a learned map (see the description); no learning gain of the case set 0.1-5 beats q(k-1) either (the claims 'the same with all four learning gains ...')"
    - claim: "the same with all four learning gains 0.1 (instead of 0.5)"
      expected: fails
      source: "Sec. 4.5, Figs. 4.8-4.9"
      case: "updating mode, all four learning gains 0.1"
      compares: ["updating mode, all four learning gains 0.1", "updating vs training-operation (switch at 4000 samples), stored gradient"]
      holds_if:
        - ["updating_q1_d1 [7000-8000]", "<", {case: "updating vs training-operation (switch at 4000 samples), stored gradient", figure: "hold_q1_d1 [7000-8000]"}]
        - ["updating_q1_d5 [7000-8000]", "<", {case: "updating vs training-operation (switch at 4000 samples), stored gradient", figure: "hold_q1_d5 [7000-8000]"}]
        - ["updating_q2_d1 [7000-8000]", "<", {case: "updating vs training-operation (switch at 4000 samples), stored gradient", figure: "hold_q2_d1 [7000-8000]"}]
        - ["updating_q2_d5 [7000-8000]", "<", {case: "updating vs training-operation (switch at 4000 samples), stored gradient", figure: "hold_q2_d5 [7000-8000]"}]
      note: "as with the gain 0.5: the updating network follows the swing by its weight changes, not by a learned map"
    - claim: "the same with all four learning gains 0.2 (instead of 0.5)"
      expected: fails
      source: "Sec. 4.5, Figs. 4.8-4.9"
      case: "updating mode, all four learning gains 0.2"
      compares: ["updating mode, all four learning gains 0.2", "updating vs training-operation (switch at 4000 samples), stored gradient"]
      holds_if:
        - ["updating_q1_d1 [7000-8000]", "<", {case: "updating vs training-operation (switch at 4000 samples), stored gradient", figure: "hold_q1_d1 [7000-8000]"}]
        - ["updating_q1_d5 [7000-8000]", "<", {case: "updating vs training-operation (switch at 4000 samples), stored gradient", figure: "hold_q1_d5 [7000-8000]"}]
        - ["updating_q2_d1 [7000-8000]", "<", {case: "updating vs training-operation (switch at 4000 samples), stored gradient", figure: "hold_q2_d1 [7000-8000]"}]
        - ["updating_q2_d5 [7000-8000]", "<", {case: "updating vs training-operation (switch at 4000 samples), stored gradient", figure: "hold_q2_d5 [7000-8000]"}]
      note: "as with the gain 0.5: the updating network follows the swing by its weight changes, not by a learned map"
    - claim: "the same with all four learning gains 1 (instead of 0.5)"
      expected: fails
      source: "Sec. 4.5, Figs. 4.8-4.9"
      case: "updating mode, all four learning gains 1"
      compares: ["updating mode, all four learning gains 1", "updating vs training-operation (switch at 4000 samples), stored gradient"]
      holds_if:
        - ["updating_q1_d1 [7000-8000]", "<", {case: "updating vs training-operation (switch at 4000 samples), stored gradient", figure: "hold_q1_d1 [7000-8000]"}]
        - ["updating_q1_d5 [7000-8000]", "<", {case: "updating vs training-operation (switch at 4000 samples), stored gradient", figure: "hold_q1_d5 [7000-8000]"}]
        - ["updating_q2_d1 [7000-8000]", "<", {case: "updating vs training-operation (switch at 4000 samples), stored gradient", figure: "hold_q2_d1 [7000-8000]"}]
        - ["updating_q2_d5 [7000-8000]", "<", {case: "updating vs training-operation (switch at 4000 samples), stored gradient", figure: "hold_q2_d5 [7000-8000]"}]
      note: "as with the gain 0.5: the updating network follows the swing by its weight changes, not by a learned map"
    - claim: "the same with all four learning gains 2 (instead of 0.5)"
      expected: fails
      source: "Sec. 4.5, Figs. 4.8-4.9"
      case: "updating mode, all four learning gains 2"
      compares: ["updating mode, all four learning gains 2", "updating vs training-operation (switch at 4000 samples), stored gradient"]
      holds_if:
        - ["updating_q1_d1 [7000-8000]", "<", {case: "updating vs training-operation (switch at 4000 samples), stored gradient", figure: "hold_q1_d1 [7000-8000]"}]
        - ["updating_q1_d5 [7000-8000]", "<", {case: "updating vs training-operation (switch at 4000 samples), stored gradient", figure: "hold_q1_d5 [7000-8000]"}]
        - ["updating_q2_d1 [7000-8000]", "<", {case: "updating vs training-operation (switch at 4000 samples), stored gradient", figure: "hold_q2_d1 [7000-8000]"}]
        - ["updating_q2_d5 [7000-8000]", "<", {case: "updating vs training-operation (switch at 4000 samples), stored gradient", figure: "hold_q2_d5 [7000-8000]"}]
      note: "as with the gain 0.5: the updating network follows the swing by its weight changes, not by a learned map"
    - claim: "the same with all four learning gains 5 (instead of 0.5)"
      expected: fails
      source: "Sec. 4.5, Figs. 4.8-4.9"
      case: "updating mode, all four learning gains 5"
      compares: ["updating mode, all four learning gains 5", "updating vs training-operation (switch at 4000 samples), stored gradient"]
      holds_if:
        - ["updating_q1_d1 [7000-8000]", "<", {case: "updating vs training-operation (switch at 4000 samples), stored gradient", figure: "hold_q1_d1 [7000-8000]"}]
        - ["updating_q1_d5 [7000-8000]", "<", {case: "updating vs training-operation (switch at 4000 samples), stored gradient", figure: "hold_q1_d5 [7000-8000]"}]
        - ["updating_q2_d1 [7000-8000]", "<", {case: "updating vs training-operation (switch at 4000 samples), stored gradient", figure: "hold_q2_d1 [7000-8000]"}]
        - ["updating_q2_d5 [7000-8000]", "<", {case: "updating vs training-operation (switch at 4000 samples), stored gradient", figure: "hold_q2_d5 [7000-8000]"}]
      note: "as with the gain 0.5: the updating network follows the swing by its weight changes, not by a learned map"
    - claim: "the NN becomes 'well-trained' (its weights no longer change) only after 3000-4000 sampling intervals, much later than the prediction converges (updating mode)"
      expected: fails
      source: "Sec. 4.5"
      case: "updating vs training-operation (switch at 4000 samples), stored gradient"
      compares: ["updating vs training-operation (switch at 4000 samples), stored gradient"]
      holds_if:
        - ["updating weights settle (sample)", ">=", 3000]
        - ["updating weights settle (sample)", "<=", 4000]
      note: "the updating weights never settle on this time-varying swing: they stay within 5 % of their final values only from sample {{updating weights settle (sample)}} of 8000, i.e. they keep changing to the end of the run (the seed itself: for a time-varying system 'well-trained' is meaningless)"
    - claim: "updating mode beats training-operation mode after the switch, with the update rule of Eq. 4.8-4.11 as printed"
      expected: fails
      source: "Sec. 4.5, Figs. 4.6-4.9; Eq. 4.8-4.11"
      case: "Eq. 4.8-4.11 read literally (gradient: literal)"
      compares: ["Eq. 4.8-4.11 read literally (gradient: literal)"]
      note: "read literally, the rule pairs the error of a prediction made d samples ago with today's activations"
      holds_if:
        - ["updating_q1_d1 [7000-8000]", "<", "trained_q1_d1 [7000-8000]"]
        - ["updating_q1_d5 [7000-8000]", "<", "trained_q1_d5 [7000-8000]"]
        - ["updating_q2_d1 [7000-8000]", "<", "trained_q2_d1 [7000-8000]"]
        - ["updating_q2_d5 [7000-8000]", "<", "trained_q2_d5 [7000-8000]"]
  plots:
    - title: "joint 1 and the relative errors of its 1-step prediction, training-operation mode (frozen at 40 s)"
      seed_figure: "Fig. 4.6"
      panels: [["arm.q[0]"], ["rel_trained.y[0]"]]
    - title: "joint 1 and the relative errors of its 1-step prediction, updating mode"
      seed_figure: "Fig. 4.8"
      panels: [["arm.q[0]"], ["rel_updating.y[0]", "rel_hold_d1.y[0]"]]
      note: "rel_hold_d1 is the error of the trivial prediction q(k-1), for scale"
