name: ch4_predictor_linear
description: >
  Seed Ch. 4.5, first experiment: the two-input two-output linear system of Eq. (4.48),
  x1' = x2 + u1, x2' = -5 x1 - 3 x2 + u2, y_i = 22 x_i + 10, sampled at Ts = 10 ms, driven by
  u1 = u2 = 10 sin(2 pi 10 t) (10 Hz, magnitude 10, held over each sample), predicted by the
  neural MIMO predictor of Ch. 4 with ten INPUT nodes U(k..k-4), Y(k-1..k-5), five HIDDEN
  nodes and five OUTPUT nodes Y^(k+d|k), d = 1..5 (Table 4.1's network). The seed trains for
  4000 samples; Table 4.1 also lists 4500-5000, so the default is training-operation mode
  with the switch at 40 s (4000 samples) and frozen weights after it; updating mode and the
  update rule of Eq. 4.8-4.11 read literally (gradient: literal, the current activations in
  place of those that made the prediction) are reproduce cases. The metrics are the
  relative RMS prediction errors of Eq. 4.16-4.17, 100 (y - y^(k|k-d)) / (y_max - y_min) in %,
  over Table 4.1's sample windows; the block chain rel = 100 nn.e / span computes them, so
  span must equal nn.y_max - nn.y_min (a test checks this).
  Not given by the seed and chosen here: the learning gains (eta = eta1 = eta_theta =
  eta1_theta = 0.5), the initial weights (uniform in (-0.5, 0.5), seed 0), both inputs in
  phase, the plant starting at x = 0, RK4 with 1 ms substeps, and the scaling ranges of
  Eq. 4.12: u in (-10, 10) and y_1 in (6.0, 17.2), y_2 in (2.0, 16.0), the inf/sup of the
  outputs over the run (Sec. 4.3.2) rounded outwards to one range that also covers
  Eq. (4.49) (a test checks that the outputs stay inside). Since the outputs of Eq. 4.48
  themselves span only 10.66 (y_1) and 13.02 (y_2), the relative errors divided by these
  ranges (11.2, 14.0) are about 5 % and 7 % lower than with the run's own sup - inf of
  Eq. 4.16. Also chosen: HIDDEN nodes of the size of Y (m = 2, hidden_size: 0) with full
  weighting matrices (coupling: full); the seed leaves m open.
simulation:
  duration: 49.99      # 5000 samples of 10 ms (Table 4.1's last window ends at 5000)
  max_step: 0.001      # RK4 substeps of the continuous plant
  jit: "off"           # a short run: the CasADi VM is faster than compiling C
blocks:
  u: {type: sine, amplitude: 10.0, frequency: 10.0, size: 2, sample_time: 0.01}
  plant:
    type: ode
    states: [x1, x2]
    inputs: {u: 2}
    rhs: ["x2 + u[0]", "-5*x1 - 3*x2 + u[1]"]
    outputs: {y: ["22*x1 + 10", "22*x2 + 10"]}
  nn:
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
    u_min: -10.0
    u_max: 10.0
    y_min: [6.0, 2.0]
    y_max: [17.2, 16.0]
    eta: 0.5
    eta1: 0.5
    eta_theta: 0.5
    eta1_theta: 0.5
    mode: training_operation
    switch_time: 40.0
    gradient: stored
    seed: 0
    init_scale: 0.5
  # relative prediction error (Eq. 4.16-4.17) in %: 100 e / (y_max - y_min), per output node
  hundred: {type: constant, value: 100.0, size: 10}
  span: {type: constant, value: [11.2, 14.0, 11.2, 14.0, 11.2, 14.0, 11.2, 14.0, 11.2, 14.0]}   # nn.y_max - nn.y_min per element of nn.e
  rel: {type: product, ops: "**/", size: 10}
connections:
  - u.y -> plant.u, nn.u
  - plant.y -> nn.y
  - nn.e -> rel.u1
  - hundred.y -> rel.u2
  - span.y -> rel.u3
log: [u.y, plant.y, nn.y_hat, nn.e, rel.y]
metrics:
  # rel_<output>_d<steps>: relative RMS prediction error in % over the windows of Table 4.1
  # (samples 0-500, 1000-1500, 2500-3000, 3500-4000, 4500-5000)
  - {name: rel_y1_d1, kind: rmse, signal: "rel.y[0]", unit: samples,
     windows: [[0, 500], [1000, 1500], [2500, 3000], [3500, 4000], [4500, 5000]]}
  - {name: rel_y2_d1, kind: rmse, signal: "rel.y[1]", unit: samples,
     windows: [[0, 500], [1000, 1500], [2500, 3000], [3500, 4000], [4500, 5000]]}
  - {name: rel_y1_d2, kind: rmse, signal: "rel.y[2]", unit: samples,
     windows: [[0, 500], [1000, 1500], [2500, 3000], [3500, 4000], [4500, 5000]]}
  - {name: rel_y2_d2, kind: rmse, signal: "rel.y[3]", unit: samples,
     windows: [[0, 500], [1000, 1500], [2500, 3000], [3500, 4000], [4500, 5000]]}
  - {name: rel_y1_d3, kind: rmse, signal: "rel.y[4]", unit: samples,
     windows: [[0, 500], [1000, 1500], [2500, 3000], [3500, 4000], [4500, 5000]]}
  - {name: rel_y2_d3, kind: rmse, signal: "rel.y[5]", unit: samples,
     windows: [[0, 500], [1000, 1500], [2500, 3000], [3500, 4000], [4500, 5000]]}
  - {name: rel_y1_d4, kind: rmse, signal: "rel.y[6]", unit: samples,
     windows: [[0, 500], [1000, 1500], [2500, 3000], [3500, 4000], [4500, 5000]]}
  - {name: rel_y2_d4, kind: rmse, signal: "rel.y[7]", unit: samples,
     windows: [[0, 500], [1000, 1500], [2500, 3000], [3500, 4000], [4500, 5000]]}
  - {name: rel_y1_d5, kind: rmse, signal: "rel.y[8]", unit: samples,
     windows: [[0, 500], [1000, 1500], [2500, 3000], [3500, 4000], [4500, 5000]]}
  - {name: rel_y2_d5, kind: rmse, signal: "rel.y[9]", unit: samples,
     windows: [[0, 500], [1000, 1500], [2500, 3000], [3500, 4000], [4500, 5000]]}
reproduce:
  experiment: "Ch. 4.5 neural predictor, linear MIMO system Eq. 4.48 (seed Table 4.1)"
  cases:
    - label: "training-operation (switch at 4000 samples), stored gradient"
      figures:
        - {metric: rel_y1_d1, index: 0, label: "rel_y1_d1 [0-500]", seed: 20.61574, source: "Table 4.1"}
        - {metric: rel_y1_d2, index: 0, label: "rel_y1_d2 [0-500]", seed: 18.59294, source: "Table 4.1"}
        - {metric: rel_y1_d3, index: 0, label: "rel_y1_d3 [0-500]", seed: 15.80285, source: "Table 4.1"}
        - {metric: rel_y1_d4, index: 0, label: "rel_y1_d4 [0-500]", seed: 15.43578, source: "Table 4.1"}
        - {metric: rel_y1_d5, index: 0, label: "rel_y1_d5 [0-500]", seed: 17.34273, source: "Table 4.1"}
        - {metric: rel_y1_d1, index: 1, label: "rel_y1_d1 [1000-1500]", seed: 3.50542, source: "Table 4.1"}
        - {metric: rel_y1_d2, index: 1, label: "rel_y1_d2 [1000-1500]", seed: 2.99628, source: "Table 4.1"}
        - {metric: rel_y1_d3, index: 1, label: "rel_y1_d3 [1000-1500]", seed: 3.24761, source: "Table 4.1"}
        - {metric: rel_y1_d4, index: 1, label: "rel_y1_d4 [1000-1500]", seed: 4.43171, source: "Table 4.1"}
        - {metric: rel_y1_d5, index: 1, label: "rel_y1_d5 [1000-1500]", seed: 5.31734, source: "Table 4.1"}
        - {metric: rel_y1_d1, index: 2, label: "rel_y1_d1 [2500-3000]", seed: 3.08927, source: "Table 4.1"}
        - {metric: rel_y1_d2, index: 2, label: "rel_y1_d2 [2500-3000]", seed: 2.26003, source: "Table 4.1"}
        - {metric: rel_y1_d3, index: 2, label: "rel_y1_d3 [2500-3000]", seed: 2.52720, source: "Table 4.1"}
        - {metric: rel_y1_d4, index: 2, label: "rel_y1_d4 [2500-3000]", seed: 3.14259, source: "Table 4.1"}
        - {metric: rel_y1_d5, index: 2, label: "rel_y1_d5 [2500-3000]", seed: 3.43695, source: "Table 4.1"}
        - {metric: rel_y1_d1, index: 3, label: "rel_y1_d1 [3500-4000]", seed: 2.87110, source: "Table 4.1"}
        - {metric: rel_y1_d2, index: 3, label: "rel_y1_d2 [3500-4000]", seed: 1.75731, source: "Table 4.1"}
        - {metric: rel_y1_d3, index: 3, label: "rel_y1_d3 [3500-4000]", seed: 2.20443, source: "Table 4.1"}
        - {metric: rel_y1_d4, index: 3, label: "rel_y1_d4 [3500-4000]", seed: 2.60701, source: "Table 4.1"}
        - {metric: rel_y1_d5, index: 3, label: "rel_y1_d5 [3500-4000]", seed: 2.60416, source: "Table 4.1"}
        - {metric: rel_y1_d1, index: 4, label: "rel_y1_d1 [4500-5000]", seed: 2.68230, source: "Table 4.1"}
        - {metric: rel_y1_d2, index: 4, label: "rel_y1_d2 [4500-5000]", seed: 1.56914, source: "Table 4.1"}
        - {metric: rel_y1_d3, index: 4, label: "rel_y1_d3 [4500-5000]", seed: 2.17914, source: "Table 4.1"}
        - {metric: rel_y1_d4, index: 4, label: "rel_y1_d4 [4500-5000]", seed: 2.38665, source: "Table 4.1"}
        - {metric: rel_y1_d5, index: 4, label: "rel_y1_d5 [4500-5000]", seed: 2.06842, source: "Table 4.1"}
        - {metric: rel_y2_d1, index: 0, label: "rel_y2_d1 [0-500]", seed: 17.47703, source: "Table 4.1"}
        - {metric: rel_y2_d2, index: 0, label: "rel_y2_d2 [0-500]", seed: 14.82588, source: "Table 4.1"}
        - {metric: rel_y2_d3, index: 0, label: "rel_y2_d3 [0-500]", seed: 14.74718, source: "Table 4.1"}
        - {metric: rel_y2_d4, index: 0, label: "rel_y2_d4 [0-500]", seed: 16.53000, source: "Table 4.1"}
        - {metric: rel_y2_d5, index: 0, label: "rel_y2_d5 [0-500]", seed: 18.53330, source: "Table 4.1"}
        - {metric: rel_y2_d1, index: 1, label: "rel_y2_d1 [1000-1500]", seed: 2.41279, source: "Table 4.1"}
        - {metric: rel_y2_d2, index: 1, label: "rel_y2_d2 [1000-1500]", seed: 2.68619, source: "Table 4.1"}
        - {metric: rel_y2_d3, index: 1, label: "rel_y2_d3 [1000-1500]", seed: 3.95526, source: "Table 4.1"}
        - {metric: rel_y2_d4, index: 1, label: "rel_y2_d4 [1000-1500]", seed: 5.09985, source: "Table 4.1"}
        - {metric: rel_y2_d5, index: 1, label: "rel_y2_d5 [1000-1500]", seed: 4.82806, source: "Table 4.1"}
        - {metric: rel_y2_d1, index: 2, label: "rel_y2_d1 [2500-3000]", seed: 1.86467, source: "Table 4.1"}
        - {metric: rel_y2_d2, index: 2, label: "rel_y2_d2 [2500-3000]", seed: 1.95556, source: "Table 4.1"}
        - {metric: rel_y2_d3, index: 2, label: "rel_y2_d3 [2500-3000]", seed: 2.69478, source: "Table 4.1"}
        - {metric: rel_y2_d4, index: 2, label: "rel_y2_d4 [2500-3000]", seed: 3.20278, source: "Table 4.1"}
        - {metric: rel_y2_d5, index: 2, label: "rel_y2_d5 [2500-3000]", seed: 2.90345, source: "Table 4.1"}
        - {metric: rel_y2_d1, index: 3, label: "rel_y2_d1 [3500-4000]", seed: 1.53732, source: "Table 4.1"}
        - {metric: rel_y2_d2, index: 3, label: "rel_y2_d2 [3500-4000]", seed: 1.60446, source: "Table 4.1"}
        - {metric: rel_y2_d3, index: 3, label: "rel_y2_d3 [3500-4000]", seed: 2.21500, source: "Table 4.1"}
        - {metric: rel_y2_d4, index: 3, label: "rel_y2_d4 [3500-4000]", seed: 2.35390, source: "Table 4.1"}
        - {metric: rel_y2_d5, index: 3, label: "rel_y2_d5 [3500-4000]", seed: 2.12424, source: "Table 4.1"}
        - {metric: rel_y2_d1, index: 4, label: "rel_y2_d1 [4500-5000]", seed: 1.35910, source: "Table 4.1"}
        - {metric: rel_y2_d2, index: 4, label: "rel_y2_d2 [4500-5000]", seed: 1.60634, source: "Table 4.1"}
        - {metric: rel_y2_d3, index: 4, label: "rel_y2_d3 [4500-5000]", seed: 2.09154, source: "Table 4.1"}
        - {metric: rel_y2_d4, index: 4, label: "rel_y2_d4 [4500-5000]", seed: 1.88261, source: "Table 4.1"}
        - {metric: rel_y2_d5, index: 4, label: "rel_y2_d5 [4500-5000]", seed: 1.69240, source: "Table 4.1"}
    - label: "updating mode, stored gradient"
      set: {nn.mode: updating}
      figures:
        - {metric: rel_y1_d1, index: 4, label: "rel_y1_d1 [4500-5000]", seed: 2.68230, source: "Table 4.1"}
        - {metric: rel_y1_d2, index: 4, label: "rel_y1_d2 [4500-5000]", seed: 1.56914, source: "Table 4.1"}
        - {metric: rel_y1_d3, index: 4, label: "rel_y1_d3 [4500-5000]", seed: 2.17914, source: "Table 4.1"}
        - {metric: rel_y1_d4, index: 4, label: "rel_y1_d4 [4500-5000]", seed: 2.38665, source: "Table 4.1"}
        - {metric: rel_y1_d5, index: 4, label: "rel_y1_d5 [4500-5000]", seed: 2.06842, source: "Table 4.1"}
        - {metric: rel_y2_d1, index: 4, label: "rel_y2_d1 [4500-5000]", seed: 1.35910, source: "Table 4.1"}
        - {metric: rel_y2_d2, index: 4, label: "rel_y2_d2 [4500-5000]", seed: 1.60634, source: "Table 4.1"}
        - {metric: rel_y2_d3, index: 4, label: "rel_y2_d3 [4500-5000]", seed: 2.09154, source: "Table 4.1"}
        - {metric: rel_y2_d4, index: 4, label: "rel_y2_d4 [4500-5000]", seed: 1.88261, source: "Table 4.1"}
        - {metric: rel_y2_d5, index: 4, label: "rel_y2_d5 [4500-5000]", seed: 1.69240, source: "Table 4.1"}
    - label: "training-operation, Eq. 4.8-4.11 read literally (gradient: literal)"
      set: {nn.gradient: literal}
      figures:
        - {metric: rel_y1_d1, index: 3, label: "rel_y1_d1 [3500-4000]", seed: 2.87110, source: "Table 4.1"}
        - {metric: rel_y1_d2, index: 3, label: "rel_y1_d2 [3500-4000]", seed: 1.75731, source: "Table 4.1"}
        - {metric: rel_y1_d3, index: 3, label: "rel_y1_d3 [3500-4000]", seed: 2.20443, source: "Table 4.1"}
        - {metric: rel_y1_d4, index: 3, label: "rel_y1_d4 [3500-4000]", seed: 2.60701, source: "Table 4.1"}
        - {metric: rel_y1_d5, index: 3, label: "rel_y1_d5 [3500-4000]", seed: 2.60416, source: "Table 4.1"}
        - {metric: rel_y2_d1, index: 3, label: "rel_y2_d1 [3500-4000]", seed: 1.53732, source: "Table 4.1"}
        - {metric: rel_y2_d2, index: 3, label: "rel_y2_d2 [3500-4000]", seed: 1.60446, source: "Table 4.1"}
        - {metric: rel_y2_d3, index: 3, label: "rel_y2_d3 [3500-4000]", seed: 2.21500, source: "Table 4.1"}
        - {metric: rel_y2_d4, index: 3, label: "rel_y2_d4 [3500-4000]", seed: 2.35390, source: "Table 4.1"}
        - {metric: rel_y2_d5, index: 3, label: "rel_y2_d5 [3500-4000]", seed: 2.12424, source: "Table 4.1"}
  claims:
    - claim: "the predictor learns: on the linear system of Eq. 4.48 the relative RMS prediction error of every output and horizon falls from the first window to the last"
      source: "Sec. 4.5, Table 4.1"
      case: "training-operation (switch at 4000 samples), stored gradient"
      compares: ["training-operation (switch at 4000 samples), stored gradient"]
      holds_if:
        - ["rel_y1_d1 [4500-5000]", "<", "rel_y1_d1 [0-500]"]
        - ["rel_y1_d2 [4500-5000]", "<", "rel_y1_d2 [0-500]"]
        - ["rel_y1_d3 [4500-5000]", "<", "rel_y1_d3 [0-500]"]
        - ["rel_y1_d4 [4500-5000]", "<", "rel_y1_d4 [0-500]"]
        - ["rel_y1_d5 [4500-5000]", "<", "rel_y1_d5 [0-500]"]
        - ["rel_y2_d1 [4500-5000]", "<", "rel_y2_d1 [0-500]"]
        - ["rel_y2_d2 [4500-5000]", "<", "rel_y2_d2 [0-500]"]
        - ["rel_y2_d3 [4500-5000]", "<", "rel_y2_d3 [0-500]"]
        - ["rel_y2_d4 [4500-5000]", "<", "rel_y2_d4 [0-500]"]
        - ["rel_y2_d5 [4500-5000]", "<", "rel_y2_d5 [0-500]"]
    - claim: "after 4000 samples of training the relative RMS prediction error is below 5 % for every output and horizon d = 1..5, and stays so with the weights frozen"
      source: "Sec. 4.5, Table 4.1"
      case: "training-operation (switch at 4000 samples), stored gradient"
      holds_if:
        - ["rel_y1_d1 [3500-4000]", "<", 5.0]
        - ["rel_y1_d2 [3500-4000]", "<", 5.0]
        - ["rel_y1_d3 [3500-4000]", "<", 5.0]
        - ["rel_y1_d4 [3500-4000]", "<", 5.0]
        - ["rel_y1_d5 [3500-4000]", "<", 5.0]
        - ["rel_y2_d1 [3500-4000]", "<", 5.0]
        - ["rel_y2_d2 [3500-4000]", "<", 5.0]
        - ["rel_y2_d3 [3500-4000]", "<", 5.0]
        - ["rel_y2_d4 [3500-4000]", "<", 5.0]
        - ["rel_y2_d5 [3500-4000]", "<", 5.0]
        - ["rel_y1_d1 [4500-5000]", "<", 5.0]
        - ["rel_y1_d2 [4500-5000]", "<", 5.0]
        - ["rel_y1_d3 [4500-5000]", "<", 5.0]
        - ["rel_y1_d4 [4500-5000]", "<", 5.0]
        - ["rel_y1_d5 [4500-5000]", "<", 5.0]
        - ["rel_y2_d1 [4500-5000]", "<", 5.0]
        - ["rel_y2_d2 [4500-5000]", "<", 5.0]
        - ["rel_y2_d3 [4500-5000]", "<", 5.0]
        - ["rel_y2_d4 [4500-5000]", "<", 5.0]
        - ["rel_y2_d5 [4500-5000]", "<", 5.0]
    - claim: "the same in updating mode"
      source: "Sec. 4.5, Table 4.1"
      case: "updating mode, stored gradient"
      holds_if:
        - ["rel_y1_d1 [4500-5000]", "<", 5.0]
        - ["rel_y1_d2 [4500-5000]", "<", 5.0]
        - ["rel_y1_d3 [4500-5000]", "<", 5.0]
        - ["rel_y1_d4 [4500-5000]", "<", 5.0]
        - ["rel_y1_d5 [4500-5000]", "<", 5.0]
        - ["rel_y2_d1 [4500-5000]", "<", 5.0]
        - ["rel_y2_d2 [4500-5000]", "<", 5.0]
        - ["rel_y2_d3 [4500-5000]", "<", 5.0]
        - ["rel_y2_d4 [4500-5000]", "<", 5.0]
        - ["rel_y2_d5 [4500-5000]", "<", 5.0]
    - claim: "the same with the update rule of Eq. 4.8-4.11 as printed (the current activations in place of those that made the prediction)"
      expected: fails
      source: "Sec. 4.5, Table 4.1; Eq. 4.8-4.11"
      case: "training-operation, Eq. 4.8-4.11 read literally (gradient: literal)"
      holds_if:
        - ["rel_y1_d1 [3500-4000]", "<", 5.0]
        - ["rel_y1_d2 [3500-4000]", "<", 5.0]
        - ["rel_y1_d3 [3500-4000]", "<", 5.0]
        - ["rel_y1_d4 [3500-4000]", "<", 5.0]
        - ["rel_y1_d5 [3500-4000]", "<", 5.0]
        - ["rel_y2_d1 [3500-4000]", "<", 5.0]
        - ["rel_y2_d2 [3500-4000]", "<", 5.0]
        - ["rel_y2_d3 [3500-4000]", "<", 5.0]
        - ["rel_y2_d4 [3500-4000]", "<", 5.0]
        - ["rel_y2_d5 [3500-4000]", "<", 5.0]
      note: "read literally, the rule pairs the error of a prediction made d samples ago with today's activations; the stored-activation reading is the default"
  plots:
    - title: "Eq. 4.48: output y_1 and the relative errors of its 1- and 5-step predictions (training until 40 s)"
      panels: [["plant.y[0]", "nn.y_hat[0]"], ["rel.y[0]", "rel.y[8]"]]
      note: "the seed gives Table 4.1 only for this system; rel.y[0] is 100 (y_1 - y^_1(k|k-1)) / span, rel.y[8] the same for d = 5"
    - title: "the first second: the network starts from random weights"
      panels: [["plant.y[0]", "nn.y_hat[0]"], ["rel.y[0]", "rel.y[8]"]]
      window: [0, 1]
