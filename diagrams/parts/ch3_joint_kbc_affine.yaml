name: ch3_joint_kbc_affine
description: >
  Knowledge-based controller of seed Ch. 3.2-3.4 for the two joints of an arm: one
  self-tuning predictor per joint (Eq. 3.9-3.12; na = 2, nb = 1, d0 = 1, horizon d set on
  stp1/stp2) and one two-channel KBC whose candidates are predicted
  from the predictors' sensitivities (prediction: affine, y^ = y^0 + g c, exact for a linear
  closed loop; not the seed's Eq. 3.14).
  It corrects the joint position reference only: qr = qd + c. Inputs: q (measured joint
  angles), qd (desired q_d(k)), qd_ahead (q_d(k+d)); outputs qr, c, status. Search: a0 = -2,
  b0 = 2 rad (twice the trajectory's largest step), c0 = 0, K = 0.5, epsilon = delta = 1e-4 rad,
  stop with the best c at a bound; inactive for the first 0.5 s while the estimates settle.
  Used by ch3_robot_kbc.yaml.
blocks:
  q_split: {type: demux, sizes: 2}
  qd_split: {type: demux, sizes: 2}
  qr_split: {type: demux, sizes: 2}
  stp1: {type: self_tuning_predictor, sample_time: 0.01, na: 2, nb: 1, d0: 1, d: 3, p0: 1000.0}
  stp2: {type: self_tuning_predictor, sample_time: 0.01, na: 2, nb: 1, d0: 1, d: 3, p0: 1000.0}
  y_hat: {type: mux, sizes: 2}
  gain: {type: mux, sizes: 2}
  kbc:
    type: kbc
    sample_time: 0.01
    size: 2
    a0: -2.0
    b0: 2.0
    c0: 0.0
    K: 0.5
    epsilon: 0.0001
    delta: 0.0001
    prediction: affine
    on_bound: stop
    start_time: 0.5
connections:
  - q_split.y1 -> stp1.y
  - q_split.y2 -> stp2.y
  - qd_split.y1 -> stp1.y_d
  - qd_split.y2 -> stp2.y_d
  - kbc.y_r -> qr_split.u
  - qr_split.y1 -> stp1.y_r
  - qr_split.y2 -> stp2.y_r
  - stp1.y_hat -> y_hat.u1
  - stp2.y_hat -> y_hat.u2
  - y_hat.y -> kbc.y_hat0
  - stp1.gain -> gain.u1
  - stp2.gain -> gain.u2
  - gain.y -> kbc.gain
inputs: {q: [q_split.u], qd: [qd_split.u, kbc.y_d], qd_ahead: [kbc.y_d_ahead]}
outputs: {qr: kbc.y_r, c: kbc.c, status: kbc.status}
