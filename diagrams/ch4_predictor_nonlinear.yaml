name: ch4_predictor_nonlinear
description: >
  Seed Ch. 4.5, second experiment: the nonlinear two-input two-output system of Eq. (4.49),
  x1' = x2 + u1, x2' = -5 (x1^2 + x1) - 3 x2 + u2, y_i = 22 x_i + 10, with the same inputs
  (u1 = u2 = 10 sin(2 pi 10 t), Ts = 10 ms), network and settings as ch4_predictor_linear.yaml
  ("using the same structure of the NN-based predictor as above"): ten INPUT nodes U(k..k-4),
  Y(k-1..k-5), five HIDDEN nodes, five OUTPUT nodes Y^(k+d|k), d = 1..5; training-operation
  mode with the switch at 4000 samples (the seed: both time-invariant systems work in this
  mode); updating mode and the literal reading of Eq. 4.8-4.11 are reproduce cases. The seed
  shows this experiment only as plots (Figs. 4.4-4.5), so the figures have no printed
  counterpart; the metrics are the relative RMS prediction errors (Eq. 4.16-4.17) in % over
  the windows of Table 4.1, computed by rel = 100 nn.e / span with span = y_max - y_min.
  Not given by the seed and chosen here: as in ch4_predictor_linear.yaml (gains 0.5, initial
  weights uniform in (-0.5, 0.5) with seed 0, inputs in phase, x(0) = 0, RK4 with 1 ms
  substeps, y_1 in (6.0, 17.2) and y_2 in (2.0, 16.0), which covers this system's outputs).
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
    rhs: ["x2 + u[0]", "-5*(x1**2 + x1) - 3*x2 + u[1]"]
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
  experiment: "Ch. 4.5 neural predictor, nonlinear MIMO system Eq. 4.49 (seed Figs. 4.4-4.5)"
  cases:
    - label: "training-operation (switch at 4000 samples), stored gradient"
      figures:
        - {metric: rel_y1_d1, index: 0, label: "rel_y1_d1 [0-500]", note: "seed: Figs. 4.4-4.5 only"}
        - {metric: rel_y1_d2, index: 0, label: "rel_y1_d2 [0-500]", note: "seed: Figs. 4.4-4.5 only"}
        - {metric: rel_y1_d3, index: 0, label: "rel_y1_d3 [0-500]", note: "seed: Figs. 4.4-4.5 only"}
        - {metric: rel_y1_d4, index: 0, label: "rel_y1_d4 [0-500]", note: "seed: Figs. 4.4-4.5 only"}
        - {metric: rel_y1_d5, index: 0, label: "rel_y1_d5 [0-500]", note: "seed: Figs. 4.4-4.5 only"}
        - {metric: rel_y2_d1, index: 0, label: "rel_y2_d1 [0-500]", note: "seed: Figs. 4.4-4.5 only"}
        - {metric: rel_y2_d2, index: 0, label: "rel_y2_d2 [0-500]", note: "seed: Figs. 4.4-4.5 only"}
        - {metric: rel_y2_d3, index: 0, label: "rel_y2_d3 [0-500]", note: "seed: Figs. 4.4-4.5 only"}
        - {metric: rel_y2_d4, index: 0, label: "rel_y2_d4 [0-500]", note: "seed: Figs. 4.4-4.5 only"}
        - {metric: rel_y2_d5, index: 0, label: "rel_y2_d5 [0-500]", note: "seed: Figs. 4.4-4.5 only"}
        - {metric: rel_y1_d1, index: 3, label: "rel_y1_d1 [3500-4000]", note: "seed: Figs. 4.4-4.5 only"}
        - {metric: rel_y1_d2, index: 3, label: "rel_y1_d2 [3500-4000]", note: "seed: Figs. 4.4-4.5 only"}
        - {metric: rel_y1_d3, index: 3, label: "rel_y1_d3 [3500-4000]", note: "seed: Figs. 4.4-4.5 only"}
        - {metric: rel_y1_d4, index: 3, label: "rel_y1_d4 [3500-4000]", note: "seed: Figs. 4.4-4.5 only"}
        - {metric: rel_y1_d5, index: 3, label: "rel_y1_d5 [3500-4000]", note: "seed: Figs. 4.4-4.5 only"}
        - {metric: rel_y2_d1, index: 3, label: "rel_y2_d1 [3500-4000]", note: "seed: Figs. 4.4-4.5 only"}
        - {metric: rel_y2_d2, index: 3, label: "rel_y2_d2 [3500-4000]", note: "seed: Figs. 4.4-4.5 only"}
        - {metric: rel_y2_d3, index: 3, label: "rel_y2_d3 [3500-4000]", note: "seed: Figs. 4.4-4.5 only"}
        - {metric: rel_y2_d4, index: 3, label: "rel_y2_d4 [3500-4000]", note: "seed: Figs. 4.4-4.5 only"}
        - {metric: rel_y2_d5, index: 3, label: "rel_y2_d5 [3500-4000]", note: "seed: Figs. 4.4-4.5 only"}
        - {metric: rel_y1_d1, index: 4, label: "rel_y1_d1 [4500-5000]", note: "seed: Figs. 4.4-4.5 only"}
        - {metric: rel_y1_d2, index: 4, label: "rel_y1_d2 [4500-5000]", note: "seed: Figs. 4.4-4.5 only"}
        - {metric: rel_y1_d3, index: 4, label: "rel_y1_d3 [4500-5000]", note: "seed: Figs. 4.4-4.5 only"}
        - {metric: rel_y1_d4, index: 4, label: "rel_y1_d4 [4500-5000]", note: "seed: Figs. 4.4-4.5 only"}
        - {metric: rel_y1_d5, index: 4, label: "rel_y1_d5 [4500-5000]", note: "seed: Figs. 4.4-4.5 only"}
        - {metric: rel_y2_d1, index: 4, label: "rel_y2_d1 [4500-5000]", note: "seed: Figs. 4.4-4.5 only"}
        - {metric: rel_y2_d2, index: 4, label: "rel_y2_d2 [4500-5000]", note: "seed: Figs. 4.4-4.5 only"}
        - {metric: rel_y2_d3, index: 4, label: "rel_y2_d3 [4500-5000]", note: "seed: Figs. 4.4-4.5 only"}
        - {metric: rel_y2_d4, index: 4, label: "rel_y2_d4 [4500-5000]", note: "seed: Figs. 4.4-4.5 only"}
        - {metric: rel_y2_d5, index: 4, label: "rel_y2_d5 [4500-5000]", note: "seed: Figs. 4.4-4.5 only"}
    - label: "updating mode, stored gradient"
      set: {nn.mode: updating}
      figures:
        - {metric: rel_y1_d1, index: 4, label: "rel_y1_d1 [4500-5000]", note: "seed: Figs. 4.4-4.5 only"}
        - {metric: rel_y1_d2, index: 4, label: "rel_y1_d2 [4500-5000]", note: "seed: Figs. 4.4-4.5 only"}
        - {metric: rel_y1_d3, index: 4, label: "rel_y1_d3 [4500-5000]", note: "seed: Figs. 4.4-4.5 only"}
        - {metric: rel_y1_d4, index: 4, label: "rel_y1_d4 [4500-5000]", note: "seed: Figs. 4.4-4.5 only"}
        - {metric: rel_y1_d5, index: 4, label: "rel_y1_d5 [4500-5000]", note: "seed: Figs. 4.4-4.5 only"}
        - {metric: rel_y2_d1, index: 4, label: "rel_y2_d1 [4500-5000]", note: "seed: Figs. 4.4-4.5 only"}
        - {metric: rel_y2_d2, index: 4, label: "rel_y2_d2 [4500-5000]", note: "seed: Figs. 4.4-4.5 only"}
        - {metric: rel_y2_d3, index: 4, label: "rel_y2_d3 [4500-5000]", note: "seed: Figs. 4.4-4.5 only"}
        - {metric: rel_y2_d4, index: 4, label: "rel_y2_d4 [4500-5000]", note: "seed: Figs. 4.4-4.5 only"}
        - {metric: rel_y2_d5, index: 4, label: "rel_y2_d5 [4500-5000]", note: "seed: Figs. 4.4-4.5 only"}
    - label: "training-operation, Eq. 4.8-4.11 read literally (gradient: literal)"
      set: {nn.gradient: literal}
      figures:
        - {metric: rel_y1_d1, index: 3, label: "rel_y1_d1 [3500-4000]", note: "seed: Figs. 4.4-4.5 only"}
        - {metric: rel_y1_d2, index: 3, label: "rel_y1_d2 [3500-4000]", note: "seed: Figs. 4.4-4.5 only"}
        - {metric: rel_y1_d3, index: 3, label: "rel_y1_d3 [3500-4000]", note: "seed: Figs. 4.4-4.5 only"}
        - {metric: rel_y1_d4, index: 3, label: "rel_y1_d4 [3500-4000]", note: "seed: Figs. 4.4-4.5 only"}
        - {metric: rel_y1_d5, index: 3, label: "rel_y1_d5 [3500-4000]", note: "seed: Figs. 4.4-4.5 only"}
        - {metric: rel_y2_d1, index: 3, label: "rel_y2_d1 [3500-4000]", note: "seed: Figs. 4.4-4.5 only"}
        - {metric: rel_y2_d2, index: 3, label: "rel_y2_d2 [3500-4000]", note: "seed: Figs. 4.4-4.5 only"}
        - {metric: rel_y2_d3, index: 3, label: "rel_y2_d3 [3500-4000]", note: "seed: Figs. 4.4-4.5 only"}
        - {metric: rel_y2_d4, index: 3, label: "rel_y2_d4 [3500-4000]", note: "seed: Figs. 4.4-4.5 only"}
        - {metric: rel_y2_d5, index: 3, label: "rel_y2_d5 [3500-4000]", note: "seed: Figs. 4.4-4.5 only"}
  claims:
    - claim: "the predictor learns: on the nonlinear system of Eq. 4.49 the relative RMS prediction error of every output and horizon falls from the first window to the last"
      source: "Sec. 4.5, Figs. 4.4-4.5"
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
  plots:
    - title: "Eq. 4.49: output y_1 and the relative errors of its 1- and 5-step predictions (training until 40 s)"
      seed_figure: "Fig. 4.4"
      panels: [["plant.y[0]"], ["rel.y[0]", "rel.y[8]"]]
    - title: "Eq. 4.49: output y_2 and the relative errors of its 1- and 5-step predictions (training until 40 s)"
      seed_figure: "Fig. 4.5"
      panels: [["plant.y[1]"], ["rel.y[1]", "rel.y[9]"]]
