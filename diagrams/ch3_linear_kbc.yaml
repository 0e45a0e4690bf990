name: ch3_linear_kbc
description: >
  Seed Ch. 3.5, first example: the open-loop linear plant
  y(k) = 0.45181 y(k-1) + 0.47546 y(k-2) - 0.04560 u(k-1) - 0.00404 u(k-2) (the boiler's A and
  B of Eq. 7.21 without its delay) under the P controller Kp = 20.9, written u = Kp (y - y_r)
  (pid sign -1: the plant's DC gain is negative; the closed loop then has a pole at -0.924).
  Three loops run side by side on the same desired trajectory: without the knowledge-based
  controller; with the KBC of Ch. 3.2-3.4 fed by the self-tuning predictor of Eq. 3.9-3.12 and
  predicting candidates by Eq. 3.14 (the seed's method, K_m = 1); and with the same KBC
  predicting candidates from the predictor's own sensitivity (prediction: affine, exact for a
  linear loop), for comparison. The prediction horizon d is a parameter of the predictors;
  the KBC must be given y_d(k+d), so the trajectory source has the same d as a parameter
  (change traj.parameters.d together with stp_ratio.d and stp_affine.d). d = 1 (the default,
  d = d0, the plant's one-sample delay) and d = 3 reproduce the seed's claim that the KBC
  lowers the RMS tracking error; with d = 2 or 4 the correction excites the closed loop's
  oscillatory mode at -0.924 and the error grows many times (see the reproduce cases).
  Not given by the seed and chosen here: the sample time (1 s, i.e. time counted in samples),
  the desired trajectory (a square wave between 5 and 15, period 100 samples, starting low;
  Eq. 3.14 needs y_d(k) != 0, so it stays positive), 1000 samples, the plant starting at rest
  (y = 0), the self-tuning predictor's structure (na = 2, nb = 1, d0 = 1: the closed loop
  from y_r to y is exactly of this form; P(0) = 1000 I, theta(0) = 0, no forgetting; for
  d > d0 the references after k are taken as held at y_d(k), future_reference: hold, since
  Eq. 3.12 leaves y_r(k+1..k+d-d0) open), the KBC
  search (a0 = -5, b0 = 5, c0 = 0, K = 0.5, delta = 0.001 as in the seed's example of
  Eq. 8.23; tolerance epsilon = 0.01; at a bound the search stops with the best c) and a
  settling period of 10 samples for the predictor's estimate before the KBC acts. The RMS
  error is taken over all 1000 samples. The seed's figures depend on its unpublished
  trajectory (the RMSE scales with its amplitude), so only the direction and rough size of
  the reduction are comparable.
simulation:
  duration: 999.0      # 1000 samples of 1 s
  jit: "off"           # a short run: the CasADi VM is faster than compiling C
blocks:
  traj:
    type: expression
    sample_time: 1.0
    parameters: {d: 1}
    outputs:
      yd: "10 - 5*(1 - 2*fmod(floor(2*t/100), 2))"
      yd_ahead: "10 - 5*(1 - 2*fmod(floor(2*(t + d)/100), 2))"
  # loop without the KBC
  servo_none: {type: pid, sample_time: 1.0, kp: 20.9, sign: -1}
  plant_none: {type: armax, sample_time: 1.0, a: [1.0, -0.45181, -0.47546], b: [-0.04560, -0.00404]}
  # loop with the KBC, candidates predicted by Eq. 3.14
  stp_ratio: {type: self_tuning_predictor, sample_time: 1.0, na: 2, nb: 1, d0: 1, d: 1, p0: 1000.0}
  kbc_ratio:
    type: kbc
    sample_time: 1.0
    a0: -5.0
    b0: 5.0
    c0: 0.0
    K: 0.5
    epsilon: 0.01
    delta: 0.001
    prediction: ratio
    K_m: 1.0
    on_bound: stop
    start_time: 10.0
  servo_ratio: {type: pid, sample_time: 1.0, kp: 20.9, sign: -1}
  plant_ratio: {type: armax, sample_time: 1.0, a: [1.0, -0.45181, -0.47546], b: [-0.04560, -0.00404]}
  # loop with the KBC, candidates predicted by the predictor's sensitivity
  stp_affine: {type: self_tuning_predictor, sample_time: 1.0, na: 2, nb: 1, d0: 1, d: 1, p0: 1000.0}
  kbc_affine:
    type: kbc
    sample_time: 1.0
    a0: -5.0
    b0: 5.0
    c0: 0.0
    K: 0.5
    epsilon: 0.01
    delta: 0.001
    prediction: affine
    on_bound: stop
    start_time: 10.0
  servo_affine: {type: pid, sample_time: 1.0, kp: 20.9, sign: -1}
  plant_affine: {type: armax, sample_time: 1.0, a: [1.0, -0.45181, -0.47546], b: [-0.04560, -0.00404]}
connections:
  - traj.yd -> servo_none.r, kbc_ratio.y_d, stp_ratio.y_d, kbc_affine.y_d, stp_affine.y_d
  - traj.yd_ahead -> kbc_ratio.y_d_ahead, kbc_affine.y_d_ahead
  - plant_none.y -> servo_none.y
  - servo_none.u -> plant_none.u
  - stp_ratio.y_hat -> kbc_ratio.y_hat0
  - kbc_ratio.y_r -> servo_ratio.r, stp_ratio.y_r
  - plant_ratio.y -> servo_ratio.y, stp_ratio.y
  - servo_ratio.u -> plant_ratio.u
  - stp_affine.y_hat -> kbc_affine.y_hat0
  - stp_affine.gain -> kbc_affine.gain
  - kbc_affine.y_r -> servo_affine.r, stp_affine.y_r
  - plant_affine.y -> servo_affine.y, stp_affine.y
  - servo_affine.u -> plant_affine.u
log: [traj.yd, plant_none.y, plant_ratio.y, plant_affine.y, kbc_ratio.c, kbc_ratio.status,
      kbc_affine.c, stp_ratio.theta, stp_ratio.e_p]
metrics:
  - {name: rmse_no_kbc, kind: rmse, signal: plant_none.y, reference: traj.yd}
  - {name: rmse_kbc, kind: rmse, signal: plant_ratio.y, reference: traj.yd}
  - {name: rmse_kbc_affine, kind: rmse, signal: plant_affine.y, reference: traj.yd}
  - {name: max_abs_c, kind: max_abs, signal: kbc_ratio.c}
reproduce:
  experiment: "Ch. 3.5 linear plant, P control Kp = 20.9, KBC (seed Figs. 3.4-3.5)"
  cases:
    - label: "d = 1 (default)"
      figures:
        - {metric: rmse_no_kbc, seed: 2.13420, source: "Sec. 3.5 text (Fig. 3.4)",
           note: "trajectory not given by the seed: ours is a square wave 5..15"}
        - {metric: rmse_kbc, seed: 1.30151, source: "Sec. 3.5 text (Fig. 3.5)", note: "Eq. 3.14 candidates"}
        - {metric: rmse_kbc_affine, note: "sensitivity-based candidates (not in the seed)"}
    - label: "d = 2"
      set: {traj.parameters: {d: 2}, stp_ratio.d: 2, stp_affine.d: 2}
      figures:
        - {metric: rmse_kbc, note: "even horizon: the correction drives the mode at -0.924"}
        - {metric: rmse_kbc_affine}
    - label: "d = 3"
      set: {traj.parameters: {d: 3}, stp_ratio.d: 3, stp_affine.d: 3}
      figures:
        - {metric: rmse_kbc, seed: 1.30151, source: "Sec. 3.5 text (Fig. 3.5)", note: "seed's d not stated"}
        - {metric: rmse_kbc_affine}
    - label: "d = 4"
      set: {traj.parameters: {d: 4}, stp_ratio.d: 4, stp_affine.d: 4}
      figures:
        - {metric: rmse_kbc, note: "even horizon: grows like d = 2"}
        - {metric: rmse_kbc_affine}
  claims:
    - claim: "the KBC lowers the RMS tracking error of the P-controlled linear plant"
      source: "Sec. 3.5, Figs. 3.4-3.5"
      case: "d = 1 (default)"
      compares: ["d = 1 (default)"]
      holds_if: [[rmse_kbc, "<", rmse_no_kbc]]
    - claim: "the KBC lowers the RMS tracking error (horizon d = 3; the seed does not state its d)"
      source: "Sec. 3.5, Figs. 3.4-3.5"
      holds_if: [[{case: "d = 3", figure: rmse_kbc}, "<", {case: "d = 1 (default)", figure: rmse_no_kbc}]]
    - claim: "the KBC lowers the RMS tracking error (horizon d = 2)"
      expected: fails
      source: "Sec. 3.5, Figs. 3.4-3.5"
      holds_if: [[{case: "d = 2", figure: rmse_kbc}, "<", {case: "d = 1 (default)", figure: rmse_no_kbc}]]
      note: "an even horizon: each correction excites the closed loop's oscillatory pole at -0.924"
  plots:
    - title: "Linear plant under P control, without and with the KBC (d = 1)"
      seed_figure: "Figs. 3.4-3.5"
      panels: [[traj.yd, plant_none.y], [traj.yd, plant_ratio.y], [kbc_ratio.c]]
      window: [0, 300]
