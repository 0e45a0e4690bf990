name: ch8_monte_carlo
description: >
  Monte-Carlo of the computing delay (seed Ch. 8): the seed treats the computing time xi as a
  random variable but simulates constant delays only. Here xi is drawn afresh at every sample
  of the computed-torque servo (Eq. 8.11-8.12, Ts = 10 ms) from U(low, high) by the
  computing-delay element; a draw xi >= Ts is a lost output (the previous torque is held: the
  seed's loss problem). The loop is the single 2-link arm of ch8_delay_margins.yaml (Table 3.1
  arm, the same cycloidal back-and-forth joint trajectory, RK4 with 1 ms substeps, arm at rest
  on the trajectory) with the gains of group 3 of Table 8.1 (zeta = 0.75, omega_n = 10 x 2 pi
  rad/s), whose constant-delay margin lies between 6 and 7 ms (seed Sec. 8.4: unstable at
  7 ms). Sweep the distribution's parameters over seeds, e.g.
  `coordsim sweep diagrams/ch8_monte_carlo.yaml --monte-carlo --grid cdelay.high=0.006:0.016:6
  --seeds 0:199`, for the probability of instability and the quantiles of J against them
  (`--set cdelay.distribution=normal` with cdelay.mean / cdelay.std for a truncated normal).
  Chosen here, not given by the seed: the default U(0, 8 ms) (mean 4 ms, largest draws beyond
  the constant-delay margin); the cost J = (1/N) sum_k e(k)^T e(k) [rad^2] over samples
  1000-1999 as in ch8_delay_margins.yaml; and the instability test: a run counts as diverged
  (unstable) when any logged signal or state leaves |v| <= 1e4 or turns NaN within the 20 s
  (a stable run stays below about 500 N m of torque and 1 rad of joint angle).
simulation:
  duration: 20.0
  max_step: 0.001
  divergence_bound: 1.0e+4
blocks:
  trajectory:
    type: move
    start: [0.0, 0.0]
    end: [0.5, -0.5]
    t1: 5.0
    repeat_period: 10.0
    profile: cycloidal
    unit: rad
  servo: {type: computed_torque, sample_time: 0.01, kp: 3947.84, kd: 94.25}
  cdelay: {type: computing_delay, sample_time: 0.01, size: 2, distribution: uniform, low: 0.0, high: 0.008}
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
  - servo.tau -> cdelay.u
  - cdelay.y -> arm.tau
  - arm.q -> error.u1
  - trajectory.y -> error.u2
  - error.y -> error_sq.u1, error_sq.u2
  - error_sq.y -> cost.u
log: [arm.q, servo.tau, cdelay.xi, cdelay.lost, cost.y]
metrics:
  - {name: J, kind: mean, signal: cost.y, unit: samples, sample_time: 0.01, windows: [[1000, 2000]]}
  - {name: lost_fraction, kind: mean, signal: cdelay.lost}
  - {name: xi_mean, kind: mean, signal: cdelay.xi}
