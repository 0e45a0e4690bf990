name: ch8_delay_margins
description: >
  Seed Ch. 8.3-8.4: the 2-link arm of Table 3.1 under the computed-torque servo Eq. (8.11)-(8.12)
  at Ts = 10 ms with a computing time delay xi between the servo and the arm (Fig. 8.1). The
  three gain groups of Table 8.1 (zeta = 0.75, omega_n = 2, 5, 10 x 2 pi rad/s) are the
  analysis loops of `coordsim report`; the default run is group 1 without delay. The delay is
  xi = n Ts + tau: `hold` (a pure delay of n samples) carries the whole samples and `cdelay` (the
  computing-delay element) the fraction tau < Ts, switching the held torque exactly at
  kTs + tau inside the integration; the report maps each xi onto these two parameters.
  The seed simulates these gains only on the two-robot system (Figs. 8.2-8.7); its stability
  observations (group 1 stable with 5 Ts, unstable with 6 Ts; group 2 unstable at 2 Ts;
  group 3 unstable at 7 ms) concern the servo loops, which the coordinators leave untouched,
  so they are checked here on the single arm. Not given by the seed and chosen here: the joint
  trajectory (a cycloidal back-and-forth move from q = (0, 0) to (0.5, -0.5) rad in 5 s, held
  until 5 s, back by 10 s, repeated: the 10 s cycle of the seed's object motion), the arm
  starting at rest on it, RK4 with 1 ms substeps, and the single-arm cost
  J = (1/N) sum_k e(k)^T e(k), e = q - q_d [rad^2], over samples 1000-1999 (the window of the
  seed's J, Eq. 8.24, which there sums internal-force and external-force errors of two arms);
  e2_max_late is the largest e^T e of the last 5 s, e2_max_early of the first 5 s (a run that
  diverges has no e2_max_late).
  For the report's cross-check the arm regulates at q = (0, 0) from a 1e-4 rad offset with
  gravity off (in the arm and in the servo's model): the delayed outputs start at zero torque,
  which is then the equilibrium, and with C(q, 0) = 0 the linearised loop is exactly the
  analysis model q'' = u(t - xi) while H(q) stays the arm's.
simulation:
  duration: 20.0
  max_step: 0.001
blocks:
  trajectory:
    type: move
    start: [0.0, 0.0]
    end: [0.5, -0.5]
    t1: 5.0
    repeat_period: 10.0
    profile: cycloidal
    unit: rad
  servo: {type: computed_torque, sample_time: 0.01, kp: 157.90, kd: 18.85}
  hold: {type: delay, sample_time: 0.01, n: 0, size: 2}
  cdelay: {type: computing_delay, sample_time: 0.01, size: 2, delay: 0.0}
  arm: {type: two_link_arm, q0: [0.0, 0.0], dq0: [0.0, 0.0]}
  error: {type: sum, signs: "+-", size: 2}
  error_sq: {type: product, ops: "**", size: 2}
  cost: {type: gain, k: [[1.0, 1.0]]}
connections:
  - trajectory.y -> servo.qd
  - trajectory.dy -> servo.dqd
  - trajectory.ddy -> servo.ddqd
  - arm.q -> servo.q
  - arm.dq -> servo.dq
  - servo.tau -> hold.u
  - hold.y -> cdelay.u
  - cdelay.y -> arm.tau
  - arm.q -> error.u1
  - trajectory.y -> error.u2
  - error.y -> error_sq.u1, error_sq.u2
  - error_sq.y -> cost.u
log: [trajectory.y, arm.q, servo.tau, cdelay.y, cdelay.lost, error.y, cost.y]
metrics:
  - {name: J, kind: mean, signal: cost.y, unit: samples, sample_time: 0.01, windows: [[1000, 2000]]}
  - {name: e2_max_late, kind: max_abs, signal: cost.y, unit: samples, sample_time: 0.01, windows: [[1500, 2001]]}
  - {name: e2_max_early, kind: max_abs, signal: cost.y, unit: samples, sample_time: 0.01, windows: [[0, 500]]}
analysis:
  # the loops are linearised at the initial state with gravity off (as in the cross-check): the seed's
  # analysis model q'' = u(t - xi) of exact computed torque
  operating_point: {at: initial, set: {arm.g: 0.0, servo.g: 0.0}}
  loops:
    - {name: "group 1", block: servo, set: {servo.kp: 157.90, servo.kd: 18.85}, alpha: 0.1,
       seed_bound: 0.0530, observations: [{delay: 0.05, stable: true, source: "Sec. 8.4: tolerates 5 Ts"},
                                           {delay: 0.06, stable: false, source: "Sec. 8.4: unstable with 6 Ts"}]}
    - {name: "group 2", block: servo, set: {servo.kp: 986.96, servo.kd: 47.12}, alpha: 0.1,
       seed_bound: 0.0212, observations: [{delay: 0.02, stable: false, source: "Sec. 8.4: unstable with 2 Ts"}]}
    - {name: "group 3", block: servo, set: {servo.kp: 3947.84, servo.kd: 94.25}, alpha: 0.1,
       seed_bound: 0.0106, observations: [{delay: 0.007, stable: false, source: "Sec. 8.4: unstable at 7 ms"}]}
  delay: {fraction: cdelay.delay, samples: hold.n}
  cost:
    metric: J
    delays: {up_to_margin: 1.25, points: 11}
    variants:
      - {label: "servo only (no coordinator on a single arm)"}
  cross_check:
    set: {trajectory.end: [0.0, 0.0], arm.q0: [1.0e-4, -1.0e-4], arm.g: 0.0, servo.g: 0.0}
    signal: arm.q
    reference: trajectory.y
    below: 0.95
    above: 1.05
  # Eq. 8.6/8.7, Eq. 8.23 and Table 8.3 of the seed's worked examples; this diagram has no
  # coordinator block, so there are no per-block counts or execution times (ch8_kbc_delay.yaml has)
  realtime: {examples: true, blocks: true, timing: true}
reproduce:
  experiment: "Ch. 8.4 computed-torque loop under computing delay, single arm (seed Table 8.1, Sec. 8.4)"
  cases:
    - label: "group 1, no delay"
      set: {servo.kp: 157.90, servo.kd: 18.85}
      figures:
        - {metric: J, note: "single-arm J [rad^2]; the seed's J (Figs. 8.2-8.4) is of the two-robot system"}
    - label: "group 1, xi = 5 Ts"
      set: {servo.kp: 157.90, servo.kd: 18.85, hold.n: 5}
      figures:
        - {metric: J, note: "seed: stable with 5 Ts (Sec. 8.4)"}
        - {metric: e2_max_early}
        - {metric: e2_max_late}
    - label: "group 1, xi = 6 Ts"
      set: {servo.kp: 157.90, servo.kd: 18.85, hold.n: 6}
      figures:
        - {metric: J, note: "seed: unstable with 6 Ts (Sec. 8.4)"}
        - {metric: e2_max_late}
    - label: "group 2, xi = 1 Ts"
      set: {servo.kp: 986.96, servo.kd: 47.12, hold.n: 1}
      figures:
        - {metric: J}
        - {metric: e2_max_early}
        - {metric: e2_max_late}
    - label: "group 2, xi = 2 Ts"
      set: {servo.kp: 986.96, servo.kd: 47.12, hold.n: 2}
      figures:
        - {metric: J, note: "seed: unstable with 2 Ts (Sec. 8.4)"}
        - {metric: e2_max_late}
    - label: "group 3, xi = 6 ms"
      set: {servo.kp: 3947.84, servo.kd: 94.25, cdelay.delay: 0.006}
      figures:
        - {metric: J}
        - {metric: e2_max_early}
        - {metric: e2_max_late}
    - label: "group 3, xi = 7 ms"
      set: {servo.kp: 3947.84, servo.kd: 94.25, cdelay.delay: 0.007}
      figures:
        - {metric: J, note: "seed: unstable at 7 ms (Sec. 8.4)"}
        - {metric: e2_max_late}
  claims:
    - claim: "group 1 (Kp 157.90, KD 18.85) can tolerate a delay of 5 Ts and becomes unstable if 6 Ts of extra delay are introduced (here: the tolerated run's error decays, max e'e of the last 5 s below that of the first 5 s, and the other run diverges; the exact margins are in coordsim report)"
      source: "Sec. 8.4, Table 8.1, Fig. 8.2"
      runs_through: ["group 1, xi = 5 Ts"]
      holds_if: [[{case: "group 1, xi = 5 Ts", figure: e2_max_late}, "<", {case: "group 1, xi = 5 Ts", figure: e2_max_early}]]
      diverges: ["group 1, xi = 6 Ts"]
    - claim: "group 2 (Kp 986.96, KD 47.12) becomes unstable if two sampling-interval delays are introduced (one is tolerated; here: a decaying against a diverging run)"
      source: "Sec. 8.4, Table 8.1, Fig. 8.3"
      runs_through: ["group 2, xi = 1 Ts"]
      holds_if: [[{case: "group 2, xi = 1 Ts", figure: e2_max_late}, "<", {case: "group 2, xi = 1 Ts", figure: e2_max_early}]]
      diverges: ["group 2, xi = 2 Ts"]
    - claim: "group 3 (Kp 3947.84, KD 94.25) becomes unstable at xi = 7 ms (6 ms is tolerated; here: a decaying against a diverging run)"
      source: "Sec. 8.4, Table 8.1, Fig. 8.4"
      runs_through: ["group 3, xi = 6 ms"]
      holds_if: [[{case: "group 3, xi = 6 ms", figure: e2_max_late}, "<", {case: "group 3, xi = 6 ms", figure: e2_max_early}]]
      diverges: ["group 3, xi = 7 ms"]
  plots:
    - title: "group 1: joint errors without delay, with 5 Ts and with 6 Ts"
      seed_figure: "Fig. 8.2"
      note: "the seed plots J against the delay for the two-robot system; these are the single-arm runs behind its 5 Ts / 6 Ts observations (the window ends just before the 6 Ts run diverges)"
      cases: ["group 1, no delay", "group 1, xi = 5 Ts", "group 1, xi = 6 Ts"]
      panels: ["error.y[0]", "error.y[1]"]
      window: [0.0, 2.6]
    - title: "group 2: joint errors with 1 Ts and with 2 Ts"
      seed_figure: "Fig. 8.3"
      cases: ["group 2, xi = 1 Ts", "group 2, xi = 2 Ts"]
      panels: ["error.y[0]", "error.y[1]"]
      window: [0.0, 2.1]
    - title: "group 3: joint errors with xi = 6 ms and 7 ms"
      seed_figure: "Fig. 8.4"
      cases: ["group 3, xi = 6 ms", "group 3, xi = 7 ms"]
      panels: ["error.y[0]", "error.y[1]"]
      window: [0.0, 3.9]
