name: ch8_kbc_delay
description: >
  Seed Ch. 8.4 on one arm: the 2-link arm of Table 3.1 under the computed-torque servo
  Eq. (8.11)-(8.12) at Ts = 10 ms with the gains of Table 8.1, coordinated by the
  knowledge-based controller of Ch. 3 (parts/ch3_joint_kbc_affine.yaml: one self-tuning
  predictor per joint, a two-channel KBC correcting the joint position reference, qr = qd + c),
  with a computing time delay xi on the controller's output. The delay is that of the whole
  digital controller (KBC and servo compute in one sample, Fig. 8.1), so it sits between the
  servo's torque and the arm, for the runs with and without the coordinator alike: `hold` (a
  pure delay of n samples) carries the whole samples of xi and `cdelay` (the computing-delay
  element) the fraction below Ts. Without the coordinator the KBC passes the reference
  through (kbc/kbc.start_time beyond the run). The default run is group 1 with the
  coordinator and no delay.
  Not given by the seed and chosen here: the desired trajectory (a square wave in joint space,
  joint 1 between 0.5 and 1.5 rad, joint 2 between 1.2 and 0.4 rad, switching every 1 s, as in
  ch3_robot_kbc.yaml: with a smooth trajectory computed torque leaves nothing to correct), the
  arm starting at rest at q = (0.5, 1.2) rad on the first level, the prediction horizon
  d = 3 samples, the KBC's search of the parts file (active from 0.5 s), RK4 with 1 ms
  substeps, 10 s of motion and the single-arm cost J = (1/N) sum_k e(k)^T e(k), e = q - q_d
  [rad^2], over samples 500-999 (the seed's Eq. 8.24 sums force errors of two arms).
  For the report's cross-check the arm regulates at its start point with gravity off (in the
  arm and in the servo's model) and the KBC off, so that the linearised loop is exactly the
  analysis model q'' = u(t - xi).
simulation:
  duration: 10.0
  max_step: 0.001
  jit: "off"
blocks:
  traj:
    type: expression
    sample_time: 0.01
    parameters: {d: 3}
    outputs:
      qd: ["1.0 - 0.5*(1 - 2*fmod(floor(t + 1e-9), 2))",
           "0.8 + 0.4*(1 - 2*fmod(floor(t + 1e-9), 2))"]
      qd_ahead: ["1.0 - 0.5*(1 - 2*fmod(floor(t + 0.01*d + 1e-9), 2))",
                 "0.8 + 0.4*(1 - 2*fmod(floor(t + 0.01*d + 1e-9), 2))"]
  zero: {type: constant, value: [0.0, 0.0]}
  kbc: {type: diagram, file: parts/ch3_joint_kbc_affine.yaml}
  servo: {type: computed_torque, sample_time: 0.01, kp: 157.90, kd: 18.85}
  hold: {type: delay, sample_time: 0.01, n: 0, size: 2}
  cdelay: {type: computing_delay, sample_time: 0.01, size: 2, delay: 0.0}
  arm: {type: two_link_arm, q0: [0.5, 1.2], dq0: [0.0, 0.0]}
  error: {type: sum, signs: "+-", size: 2}
  error_sq: {type: product, ops: "**", size: 2}
  cost: {type: gain, k: [[1.0, 1.0]]}
connections:
  - traj.qd -> kbc.qd, error.u2
  - traj.qd_ahead -> kbc.qd_ahead
  - kbc.qr -> servo.qd
  - zero.y -> servo.dqd, servo.ddqd
  - arm.q -> servo.q, kbc.q, error.u1
  - arm.dq -> servo.dq
  - servo.tau -> hold.u
  - hold.y -> cdelay.u
  - cdelay.y -> arm.tau
  - error.y -> error_sq.u1, error_sq.u2
  - error_sq.y -> cost.u
log: [traj.qd, kbc.qr, kbc.c, arm.q, servo.tau, cdelay.y, cost.y]
metrics:
  - {name: J, kind: mean, signal: cost.y, unit: samples, sample_time: 0.01, windows: [[500, 1000]]}
analysis:
  # the loops are linearised at the initial state with gravity off (as in the cross-check): the seed's
  # analysis model q'' = u(t - xi) of exact computed torque
  operating_point: {at: initial, set: {arm.g: 0.0, servo.g: 0.0}}
  loops:
    - {name: "group 1", block: servo, set: {servo.kp: 157.90, servo.kd: 18.85}, alpha: 0.1, seed_bound: 0.0530,
       observations: [{delay: 0.05, stable: true, source: "Sec. 8.4: tolerates 5 Ts"},
                      {delay: 0.06, stable: false, source: "Sec. 8.4: unstable with 6 Ts"}]}
    - {name: "group 3", block: servo, set: {servo.kp: 3947.84, servo.kd: 94.25}, alpha: 0.1, seed_bound: 0.0106,
       observations: [{delay: 0.007, stable: false, source: "Sec. 8.4: unstable at 7 ms"}]}
  delay: {fraction: cdelay.delay, samples: hold.n}
  cost:
    metric: J
    delays: {up_to_margin: 1.25, points: 11}
    variants:
      - {label: "with coordinator (KBC)"}
      - {label: "without coordinator", set: {kbc/kbc.start_time: 1.0e+9}}
  cross_check:
    set: {traj.outputs: {qd: ["0.5", "1.2"], qd_ahead: ["0.5", "1.2"]}, arm.q0: [0.5001, 1.1999],
          arm.g: 0.0, servo.g: 0.0, kbc/kbc.start_time: 1.0e+9}
    signal: arm.q
    reference: traj.qd
  realtime: {examples: true, blocks: true, timing: true}
reproduce:
  experiment: "Ch. 8.4 on one arm: computing delay with and without the KBC, gain group 1 (seed Fig. 8.2)"
  cases:
    - label: "without coordinator, xi = 0"
      set: {kbc/kbc.start_time: 1.0e+9}
      figures: [{metric: J, note: "rad^2, the single-arm cost over samples 500-999"}]
    - label: "with the KBC, xi = 0"
      figures: [{metric: J}]
    - label: "without coordinator, xi = 20 ms"
      set: {kbc/kbc.start_time: 1.0e+9, hold.n: 2}
      figures: [{metric: J}]
    - label: "with the KBC, xi = 20 ms"
      set: {hold.n: 2}
      figures: [{metric: J}]
    - label: "without coordinator, xi = 30 ms"
      set: {kbc/kbc.start_time: 1.0e+9, hold.n: 3}
      figures: [{metric: J}]
    - label: "with the KBC, xi = 30 ms"
      set: {hold.n: 3}
      figures: [{metric: J}]
    - label: "with the KBC, its predictors' input delay d0 = 3 (1 + the delay's samples), xi = 20 ms"
      set: {hold.n: 2, kbc/stp1.d0: 3, kbc/stp2.d0: 3}
      figures: [{metric: J}]
  claims:
    - claim: "the KBC improves the performance (lowers J) without a computing delay"
      source: "Sec. 8.4, Fig. 8.2"
      holds_if: [[{case: "with the KBC, xi = 0", figure: J}, "<", {case: "without coordinator, xi = 0", figure: J}]]
    - claim: "the system performance is improved by adding the KBC for different computing time delays (here: the KBC's run at 20 and 30 ms, which the uncoordinated arm tolerates, does not diverge)"
      source: "Sec. 8.4, Fig. 8.2"
      expected: fails
      runs_through: ["without coordinator, xi = 20 ms", "without coordinator, xi = 30 ms", "with the KBC, xi = 20 ms", "with the KBC, xi = 30 ms"]
      note: "the arm under the KBC diverges at 20 ms and 30 ms where it runs through without it; giving the KBC's self-tuning predictors the delay in their input delay (d0 = 3) does not remove it (case 'd0 = 3'): the cause is not yet found"
  plots:
    - title: "J against the computing delay, one arm, gain group 1: without and with the KBC"
      seed_figure: "Fig. 8.2"
      figure: J
      x_label: "computing delay xi [ms]"
      log_y: true
      curves:
        - {label: "without coordinator", cases: ["without coordinator, xi = 0", "without coordinator, xi = 20 ms", "without coordinator, xi = 30 ms"], x: [0, 20, 30]}
        - {label: "with the KBC", cases: ["with the KBC, xi = 0", "with the KBC, xi = 20 ms", "with the KBC, xi = 30 ms"], x: [0, 20, 30]}
    - title: "the arm under the KBC at 20 ms of delay: joint 1 and the KBC's correction"
      cases: ["without coordinator, xi = 20 ms", "with the KBC, xi = 20 ms"]
      panels: [["traj.qd[0]", "arm.q[0]"], "kbc.c[0]"]
      window: [0.0, 4.0]
