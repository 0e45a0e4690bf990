name: ch8_two_robots
description: >
  Seed Ch. 8.4-8.5 on the coordinated two-robot system (Tables 8.2 and 8.4, Figs. 8.2-8.7): two
  2-link arms (Table 3.1) rigidly holding a 5 kg object, each under its own computed-torque
  servo (parts/two_arm_servo.yaml, the Ch. 5.5 / 7.7 configuration, Table 8.1 gains, Ts = 10 ms),
  with no coordinator, with the KBC of Ch. 5 (kbc_multi, neural predictor, X accelerations, as
  in ch5_two_robots_kbc) or with the NNBC of Ch. 7 (nnbc, as in ch7_two_robots_nnbc); one of
  them at a time (`kbc.start_time` beyond the run switches the KBC off, `nnbc.enabled` the
  NNBC). The computing delay xi and the lost outputs act on the whole digital controller's
  output (coordinator and servos compute in one sample, Fig. 8.1): the torque of each arm,
  servo plus NNBC, goes through `hold` (n whole samples of xi) and `cdelay` (the fraction of
  xi below Ts, and the lost outputs), and the servo level receives the delayed torque (its
  input tau_c carries the delayed total minus the servo's own torque, so the plant gets the
  delayed total exactly). The KBC's corrections reach the servos through the desired
  accelerations, so they are delayed with the servos' torques. The cost is Eq. 8.24,
  J = (1/N) sum_k (E_I^T E_I + E_e^T E_e), E_I = (f1 - f2)/2, E_e = f_ext,d - (f1 + f2), over
  samples 1000-1999, as in ch8_output_loss. Losses: ten consecutive outputs lost at the
  maximum velocity of the object (t = 12.5 s) or at its minimum (-0.4 m/s, t = 17.5 s).
  Chosen here (the seed gives none of it): everything ch5_two_robots_kbc and
  ch7_two_robots_nnbc choose (bases 2 m apart, the object at height 1 m moving in X from 0.5 to
  1.5 m in 5 s and back, cycloidal, repeated; elbow branches -1/+1; the KBC's search, predictor
  and 3 s warm-up; the NNBC's network, D and gains), 20 s of motion, the coordinators' tuning
  kept for the gain groups 2 and 3. `simulation.jit: off` (the closed chain compiles slowly).
  The servo level's torque sums (tau1, tau2 of the part file) are discrete at 10 ms, so they
  would take a delayed torque that switches inside a sample only at the next sample: the cases
  with a delay that is not a whole number of samples run them at 1 ms (`servo/tau1.sample_time`), so that the switch at t_k + xi reaches the arms in time
  (a test compares such a run with ch8_output_loss, where the delay element drives the arms
  directly).
simulation: {duration: 20.0, max_step: 0.001, jit: "off"}
blocks:
  traj: {type: move, start: [0.5, 1.0], end: [1.5, 1.0], t0: 0.0, t1: 5.0, repeat_period: 10.0,
         profile: cycloidal, sample_time: 0.01, unit: m}
  fs: {type: force_sharing, mass: 5.0, sigma: [0.5, 0.5], f_b: [0.0, 0.0], sample_time: 0.01}
  servo: {type: diagram, file: parts/two_arm_servo.yaml, set: {chain.mass: 5.0}}
  kbc:
    type: kbc_multi
    sample_time: 0.01
    predictor: nn
    axes: x
    mass: 5.0
    a0: -5.0
    b0: 5.0
    K: 0.5
    delta: 0.001
    epsilon: 0.05
    max_rounds: 2
    sign_points: [[0.5, 1.0], [1.0, 1.0], [1.5, 1.0]]
    start_time: 3.0
    excitation_std: 0.5
    horizon: 3
    use_horizon: 1
    nn_hidden: 5
    nn_hidden_size: 2
    nn_u_min: [0.0, 0.0, 0.0, 0.0, -5.0, -5.0, -5.0, -5.0]
    nn_u_max: [2.0, 2.0, 2.0, 2.0, 5.0, 5.0, 5.0, 5.0]
    nn_y_min: [-40.0, -10.0, -40.0, -10.0]
    nn_y_max: [40.0, 60.0, 40.0, 60.0]
    nn_eta: 1.0
    nn_eta1: 1.0
    nn_seed: 0
  nnbc:
    type: nnbc
    sample_time: 0.01
    enabled: false
    hidden: 15
    hidden_size: 4
    direction: internal
    push_penalty: 0.1
    operating_point: [1.0, 1.0]
    base_distance: 2.0
    mass: 5.0
    tau_max: 50.0
    q_range: [[-3.141592653589793, 3.141592653589793]]
    force_range: [[-200.0, 200.0]]
    tau_range: [[-400.0, 400.0]]
    eta: 0.001
    eta1: 0.001
    eta_theta: 0.001
    eta1_theta: 0.001
    seed: 0
    init_spread: 0.1
  tau_p: {type: mux, sizes: [2, 2]}
  total: {type: sum, signs: "++", size: 4, sample_time: 0.01}
  hold: {type: delay, sample_time: 0.01, n: 0, size: 4}
  cdelay: {type: computing_delay, sample_time: 0.01, size: 4, delay: 0.0}
  extra: {type: sum, signs: "+-", size: 4}
  split: {type: demux, sizes: [2, 2]}
  e_ext: {type: sum, signs: "+-", size: 2}
  errors: {type: mux, sizes: [2, 2]}
  err_sq: {type: product, ops: "**", size: 4}
  cost: {type: gain, k: [[1.0, 1.0, 1.0, 1.0]]}
connections:
  - traj.y -> servo.p_d, kbc.p1_d, kbc.p2_d
  - traj.dy -> servo.v_d
  - traj.ddy -> fs.a, kbc.a1_d, kbc.a2_d
  - kbc.a1_dm -> servo.a1_d
  - kbc.a2_dm -> servo.a2_d
  - servo.f1 -> kbc.f1, nnbc.f1
  - servo.f2 -> kbc.f2, nnbc.f2
  - servo.q1 -> nnbc.q1
  - servo.q2 -> nnbc.q2
  - fs.f1d -> nnbc.f1d
  - fs.f2d -> nnbc.f2d
  - servo.tau1 -> nnbc.tau1
  - servo.tau2 -> nnbc.tau2
  - servo.tau_p1 -> tau_p.u1
  - servo.tau_p2 -> tau_p.u2
  - tau_p.y -> total.u1, extra.u2
  - nnbc.tau_c -> total.u2
  - total.y -> hold.u
  - hold.y -> cdelay.u
  - cdelay.y -> extra.u1
  - extra.y -> split.u
  - split.y1 -> servo.tau_c1
  - split.y2 -> servo.tau_c2
  - fs.f_d -> e_ext.u1
  - servo.f_ext -> e_ext.u2
  - servo.f_int -> errors.u1
  - e_ext.y -> errors.u2
  - errors.y -> err_sq.u1, err_sq.u2
  - err_sq.y -> cost.u
log: [traj.y, traj.dy, servo.p, servo.f_int, e_ext.y, cdelay.lost, cost.y, kbc.c, kbc.f_int_hat, nnbc.tau_c,
      servo.tau1, servo.tau2]
metrics:
  - {name: J, kind: mean, signal: cost.y, unit: samples, sample_time: 0.01, windows: [[1000, 2000]]}
  - {name: rms_f_int, kind: rmse, signal: servo.f_int, unit: samples, sample_time: 0.01, windows: [[1000, 2000]]}
  - {name: rms_c, kind: rmse, signal: "kbc.c[0]", unit: samples, sample_time: 0.01, windows: [[1000, 2000]]}
analysis:
  # the uncoordinated loop linearised at rest on the plan with gravity off (an equilibrium, as in
  # ch8_output_loss); the KBC's along the run at t = 10 s (its network trained): a frozen
  # linearisation, not an equilibrium. (The NNBC's loop at t = 10 s is left out: its
  # linearisation fails inside the analysis with a non-converging SVD.)
  loops:
    - {name: "group 1, without coordinator", block: servo/servo1, alpha: 0.1, seed_bound: 0.0530,
       set: {kbc.start_time: 1.0e+9, kbc.excitation_std: 0.0},
       operating_point: {at: initial, set: {servo/chain.g: 0.0, servo/servo1.g: 0.0, servo/servo2.g: 0.0}}}
    - {name: "group 1, with the KBC (t = 10 s)", block: servo/servo1, alpha: 0.1, seed_bound: 0.0530,
       operating_point: 10.0}
  delay: {fraction: cdelay.delay, samples: hold.n}
  cost:
    metric: J
    delays: [0.0, 0.02, 0.04]
    variants:
      - {label: "without coordinator", set: {kbc.start_time: 1.0e+9, kbc.excitation_std: 0.0}}
      - {label: "with the KBC"}
      - {label: "with the NNBC", set: {kbc.start_time: 1.0e+9, kbc.excitation_std: 0.0, nnbc.enabled: true}}
  losses:
    metric: J
    loop: "group 1, with the KBC (t = 10 s)"
    variants:
      - {label: "without coordinator", set: {kbc.start_time: 1.0e+9, kbc.excitation_std: 0.0}}
      - {label: "with the KBC"}
      - {label: "with the NNBC", set: {kbc.start_time: 1.0e+9, kbc.excitation_std: 0.0, nnbc.enabled: true}}
    cases:
      - {label: "no output loss", seed: [92.584, 13.228, 0.641]}
      - {label: "lose 10 outputs at the point of maximum velocity (t = 12.5 s)",
         set: {cdelay.loss_start: 12.5, cdelay.loss_count: 10}, seed: [92.670, 13.224, 0.652]}
      - {label: "lose 10 outputs at the point of minimum velocity (t = 17.5 s)",
         set: {cdelay.loss_start: 17.5, cdelay.loss_count: 10}, seed: [92.678, 13.218, 0.659]}
reproduce:
  experiment: "Ch. 8.4-8.5 computing delay and lost outputs on two arms holding a 5 kg object: no coordinator, KBC, NNBC (seed Tables 8.2, 8.4, Figs. 8.2-8.7)"
  cases:
    - label: "no coordinator, no output loss"
      set: {kbc.start_time: 1.0e+9, kbc.excitation_std: 0.0}
      figures:
        - {metric: J, seed: 92.584, source: "Tables 8.2, 8.4, without the KBC / NNBC"}
        - {metric: rms_f_int, element: 0, label: "rms_f_int X"}
    - label: "no coordinator, 10 outputs lost at maximum velocity"
      set: {kbc.start_time: 1.0e+9, kbc.excitation_std: 0.0, cdelay.loss_start: 12.5, cdelay.loss_count: 10}
      figures:
        - {metric: J, seed: 92.67, source: "Tables 8.2, 8.4, without the KBC / NNBC"}
        - {metric: J, relative_to: "no coordinator, no output loss", label: "J change vs no loss (%)", note: "a reduction in %: negative is a rise"}
    - label: "no coordinator, 10 outputs lost at minimum velocity"
      set: {kbc.start_time: 1.0e+9, kbc.excitation_std: 0.0, cdelay.loss_start: 17.5, cdelay.loss_count: 10}
      figures:
        - {metric: J, seed: 92.678, source: "Tables 8.2, 8.4, without the KBC / NNBC"}
        - {metric: J, relative_to: "no coordinator, no output loss", label: "J change vs no loss (%)", note: "a reduction in %: negative is a rise"}
    - label: "KBC, no output loss"
      figures:
        - {metric: J, seed: 13.228, source: "Table 8.2, with the KBC"}
        - {metric: rms_f_int, element: 0, label: "rms_f_int X"}
    - label: "KBC, 10 outputs lost at maximum velocity"
      set: {cdelay.loss_start: 12.5, cdelay.loss_count: 10}
      figures:
        - {metric: J, seed: 13.224, source: "Table 8.2, with the KBC"}
        - {metric: J, relative_to: "KBC, no output loss", label: "J change vs no loss (%)", note: "a reduction in %: negative is a rise"}
    - label: "KBC, 10 outputs lost at minimum velocity"
      set: {cdelay.loss_start: 17.5, cdelay.loss_count: 10}
      figures:
        - {metric: J, seed: 13.218, source: "Table 8.2, with the KBC"}
        - {metric: J, relative_to: "KBC, no output loss", label: "J change vs no loss (%)", note: "a reduction in %: negative is a rise"}
    - label: "NNBC, no output loss"
      set: {kbc.start_time: 1.0e+9, kbc.excitation_std: 0.0, nnbc.enabled: true}
      figures:
        - {metric: J, seed: 0.641, source: "Table 8.4, with the NNBC"}
        - {metric: rms_f_int, element: 0, label: "rms_f_int X"}
    - label: "NNBC, 10 outputs lost at maximum velocity"
      set: {kbc.start_time: 1.0e+9, kbc.excitation_std: 0.0, nnbc.enabled: true, cdelay.loss_start: 12.5, cdelay.loss_count: 10}
      figures:
        - {metric: J, seed: 0.652, source: "Table 8.4, with the NNBC"}
        - {metric: J, relative_to: "NNBC, no output loss", label: "J change vs no loss (%)", note: "a reduction in %: negative is a rise"}
    - label: "NNBC, 10 outputs lost at minimum velocity"
      set: {kbc.start_time: 1.0e+9, kbc.excitation_std: 0.0, nnbc.enabled: true, cdelay.loss_start: 17.5, cdelay.loss_count: 10}
      figures:
        - {metric: J, seed: 0.659, source: "Table 8.4, with the NNBC"}
        - {metric: J, relative_to: "NNBC, no output loss", label: "J change vs no loss (%)", note: "a reduction in %: negative is a rise"}
    - label: "no coordinator, group 1, xi = 20 ms"
      set: {kbc.start_time: 1.0e+9, kbc.excitation_std: 0.0, hold.n: 2}
      figures:
        - {metric: J}
    - label: "KBC, group 1, xi = 20 ms"
      set: {hold.n: 2}
      figures:
        - {metric: J}
    - label: "NNBC, group 1, xi = 20 ms"
      set: {kbc.start_time: 1.0e+9, kbc.excitation_std: 0.0, nnbc.enabled: true, hold.n: 2}
      figures:
        - {metric: J}
    - label: "no coordinator, group 1, xi = 40 ms"
      set: {kbc.start_time: 1.0e+9, kbc.excitation_std: 0.0, hold.n: 4}
      figures:
        - {metric: J}
    - label: "KBC, group 1, xi = 40 ms"
      set: {hold.n: 4}
      figures:
        - {metric: J}
    - label: "NNBC, group 1, xi = 40 ms"
      set: {kbc.start_time: 1.0e+9, kbc.excitation_std: 0.0, nnbc.enabled: true, hold.n: 4}
      figures:
        - {metric: J}
    - label: "no coordinator, group 1, xi = 50 ms"
      set: {kbc.start_time: 1.0e+9, kbc.excitation_std: 0.0, hold.n: 5}
      figures:
        - {metric: J}
    - label: "KBC, group 1, xi = 50 ms"
      set: {hold.n: 5}
      figures:
        - {metric: J}
        - {metric: rms_c, label: "rms c", note: "m/s^2 RMS of arm 1's X correction over samples 1000-1999 (the search bounds are a0, b0)"}
    - label: "NNBC, group 1, xi = 50 ms"
      set: {kbc.start_time: 1.0e+9, kbc.excitation_std: 0.0, nnbc.enabled: true, hold.n: 5}
      figures:
        - {metric: J}
    - label: "no coordinator, group 2, xi = 0 ms"
      set: {kbc.start_time: 1.0e+9, kbc.excitation_std: 0.0, servo/servo1.kp: 986.96, servo/servo1.kd: 47.12, servo/servo2.kp: 986.96, servo/servo2.kd: 47.12}
      figures:
        - {metric: J}
    - label: "KBC, group 2, xi = 0 ms"
      set: {servo/servo1.kp: 986.96, servo/servo1.kd: 47.12, servo/servo2.kp: 986.96, servo/servo2.kd: 47.12}
      figures:
        - {metric: J}
    - label: "NNBC, group 2, xi = 0 ms"
      set: {kbc.start_time: 1.0e+9, kbc.excitation_std: 0.0, nnbc.enabled: true, servo/servo1.kp: 986.96, servo/servo1.kd: 47.12, servo/servo2.kp: 986.96, servo/servo2.kd: 47.12}
      figures:
        - {metric: J}
    - label: "no coordinator, group 2, xi = 10 ms"
      set: {kbc.start_time: 1.0e+9, kbc.excitation_std: 0.0, servo/servo1.kp: 986.96, servo/servo1.kd: 47.12, servo/servo2.kp: 986.96, servo/servo2.kd: 47.12, hold.n: 1}
      figures:
        - {metric: J}
    - label: "KBC, group 2, xi = 10 ms"
      set: {servo/servo1.kp: 986.96, servo/servo1.kd: 47.12, servo/servo2.kp: 986.96, servo/servo2.kd: 47.12, hold.n: 1}
      figures:
        - {metric: J}
        - {metric: rms_c, label: "rms c", note: "m/s^2 RMS of arm 1's X correction over samples 1000-1999 (the search bounds are a0, b0)"}
    - label: "NNBC, group 2, xi = 10 ms"
      set: {kbc.start_time: 1.0e+9, kbc.excitation_std: 0.0, nnbc.enabled: true, servo/servo1.kp: 986.96, servo/servo1.kd: 47.12, servo/servo2.kp: 986.96, servo/servo2.kd: 47.12, hold.n: 1}
      figures:
        - {metric: J}
        - {metric: J, relative_to: "NNBC, group 2, xi = 0 ms", label: "J change vs no delay (%)", note: "a reduction in %: negative is a rise"}
    - label: "no coordinator, group 2, xi = 20 ms"
      set: {kbc.start_time: 1.0e+9, kbc.excitation_std: 0.0, servo/servo1.kp: 986.96, servo/servo1.kd: 47.12, servo/servo2.kp: 986.96, servo/servo2.kd: 47.12, hold.n: 2}
      figures:
        - {metric: J}
    - label: "KBC, group 2, xi = 20 ms"
      set: {servo/servo1.kp: 986.96, servo/servo1.kd: 47.12, servo/servo2.kp: 986.96, servo/servo2.kd: 47.12, hold.n: 2}
      figures:
        - {metric: J}
    - label: "NNBC, group 2, xi = 20 ms"
      set: {kbc.start_time: 1.0e+9, kbc.excitation_std: 0.0, nnbc.enabled: true, servo/servo1.kp: 986.96, servo/servo1.kd: 47.12, servo/servo2.kp: 986.96, servo/servo2.kd: 47.12, hold.n: 2}
      figures:
        - {metric: J}
        - {metric: J, relative_to: "NNBC, group 2, xi = 0 ms", label: "J change vs no delay (%)", note: "a reduction in %: negative is a rise"}
    - label: "no coordinator, group 3, xi = 0 ms"
      set: {kbc.start_time: 1.0e+9, kbc.excitation_std: 0.0, servo/servo1.kp: 3947.84, servo/servo1.kd: 94.25, servo/servo2.kp: 3947.84, servo/servo2.kd: 94.25}
      figures:
        - {metric: J}
    - label: "KBC, group 3, xi = 0 ms"
      set: {servo/servo1.kp: 3947.84, servo/servo1.kd: 94.25, servo/servo2.kp: 3947.84, servo/servo2.kd: 94.25}
      figures:
        - {metric: J}
    - label: "NNBC, group 3, xi = 0 ms"
      set: {kbc.start_time: 1.0e+9, kbc.excitation_std: 0.0, nnbc.enabled: true, servo/servo1.kp: 3947.84, servo/servo1.kd: 94.25, servo/servo2.kp: 3947.84, servo/servo2.kd: 94.25}
      figures:
        - {metric: J}
    - label: "no coordinator, group 3, xi = 5 ms"
      set: {kbc.start_time: 1.0e+9, kbc.excitation_std: 0.0, servo/servo1.kp: 3947.84, servo/servo1.kd: 94.25, servo/servo2.kp: 3947.84, servo/servo2.kd: 94.25, cdelay.delay: 0.005, servo/tau1.sample_time: 0.001, servo/tau2.sample_time: 0.001}
      figures:
        - {metric: J}
    - label: "KBC, group 3, xi = 5 ms"
      set: {servo/servo1.kp: 3947.84, servo/servo1.kd: 94.25, servo/servo2.kp: 3947.84, servo/servo2.kd: 94.25, cdelay.delay: 0.005, servo/tau1.sample_time: 0.001, servo/tau2.sample_time: 0.001}
      figures:
        - {metric: J}
    - label: "NNBC, group 3, xi = 5 ms"
      set: {kbc.start_time: 1.0e+9, kbc.excitation_std: 0.0, nnbc.enabled: true, servo/servo1.kp: 3947.84, servo/servo1.kd: 94.25, servo/servo2.kp: 3947.84, servo/servo2.kd: 94.25, cdelay.delay: 0.005, servo/tau1.sample_time: 0.001, servo/tau2.sample_time: 0.001}
      figures:
        - {metric: J}
        - {metric: J, relative_to: "NNBC, group 3, xi = 0 ms", label: "J change vs no delay (%)", note: "a reduction in %: negative is a rise"}
    - label: "no coordinator, group 3, xi = 8 ms"
      set: {kbc.start_time: 1.0e+9, kbc.excitation_std: 0.0, servo/servo1.kp: 3947.84, servo/servo1.kd: 94.25, servo/servo2.kp: 3947.84, servo/servo2.kd: 94.25, cdelay.delay: 0.008, servo/tau1.sample_time: 0.001, servo/tau2.sample_time: 0.001}
      figures:
        - {metric: J}
    - label: "KBC, group 3, xi = 8 ms"
      set: {servo/servo1.kp: 3947.84, servo/servo1.kd: 94.25, servo/servo2.kp: 3947.84, servo/servo2.kd: 94.25, cdelay.delay: 0.008, servo/tau1.sample_time: 0.001, servo/tau2.sample_time: 0.001}
      figures:
        - {metric: J}
    - label: "NNBC, group 3, xi = 8 ms"
      set: {kbc.start_time: 1.0e+9, kbc.excitation_std: 0.0, nnbc.enabled: true, servo/servo1.kp: 3947.84, servo/servo1.kd: 94.25, servo/servo2.kp: 3947.84, servo/servo2.kd: 94.25, cdelay.delay: 0.008, servo/tau1.sample_time: 0.001, servo/tau2.sample_time: 0.001}
      figures:
        - {metric: J}
        - {metric: J, relative_to: "NNBC, group 3, xi = 0 ms", label: "J change vs no delay (%)", note: "a reduction in %: negative is a rise"}
    - label: "KBC reading the force prediction after the delay (d = 2), group 2, xi = 10 ms"
      set: {servo/servo1.kp: 986.96, servo/servo1.kd: 47.12, servo/servo2.kp: 986.96, servo/servo2.kd: 47.12, hold.n: 1, kbc.use_horizon: 2}
      figures:
        - {metric: J, note: "the KBC's rules read the predicted force at d = 1 + the whole samples of delay"}
    - label: "KBC reading the force prediction after the delay (d = 3), group 1, xi = 20 ms"
      set: {hold.n: 2, kbc.use_horizon: 3}
      figures:
        - {metric: J}
    - label: "KBC reading the force prediction after the delay (d = 6), group 1, xi = 50 ms"
      set: {hold.n: 5, kbc.horizon: 6, kbc.use_horizon: 6}
      figures:
        - {metric: J}
        - {metric: rms_c, label: "rms c, KBC d = 6", note: "m/s^2 RMS of arm 1's X correction over samples 1000-1999"}
        - {metric: J, relative_to: "no coordinator, group 1, xi = 50 ms", label: "J change vs no coordinator (%)", note: "a reduction in %: negative is a rise"}
  claims:
    - claim: "the KBC lowers the cost J of Eq. 8.24, with no output loss and with ten outputs lost at the maximum or the minimum velocity"
      source: "Sec. 8.4, Table 8.2"
      holds_if:
        - [{case: "KBC, no output loss", figure: "J"}, "<", {case: "no coordinator, no output loss", figure: "J"}]
        - [{case: "KBC, 10 outputs lost at maximum velocity", figure: "J"}, "<", {case: "no coordinator, 10 outputs lost at maximum velocity", figure: "J"}]
        - [{case: "KBC, 10 outputs lost at minimum velocity", figure: "J"}, "<", {case: "no coordinator, 10 outputs lost at minimum velocity", figure: "J"}]
    - claim: "the KBC is not sensitive to the loss problem (here: ten lost outputs change its J by less than 1 %)"
      source: "Sec. 8.4, Table 8.2"
      expected: fails
      note: "ten lost outputs add to J about what they add without a coordinator (compare the J columns), but the KBC leaves so small a J that this is a large fraction of it; the seed's KBC column, far larger, hides it"
      holds_if:
        - [{case: "KBC, 10 outputs lost at maximum velocity", figure: "J change vs no loss (%)"}, ">", -1.0]
        - [{case: "KBC, 10 outputs lost at maximum velocity", figure: "J change vs no loss (%)"}, "<", 1.0]
        - [{case: "KBC, 10 outputs lost at minimum velocity", figure: "J change vs no loss (%)"}, ">", -1.0]
        - [{case: "KBC, 10 outputs lost at minimum velocity", figure: "J change vs no loss (%)"}, "<", 1.0]
    - claim: "the NNBC lowers the cost J of Eq. 8.24, with no output loss and with ten outputs lost at the maximum or the minimum velocity"
      source: "Sec. 8.5, Table 8.4"
      holds_if:
        - [{case: "NNBC, no output loss", figure: "J"}, "<", {case: "no coordinator, no output loss", figure: "J"}]
        - [{case: "NNBC, 10 outputs lost at maximum velocity", figure: "J"}, "<", {case: "no coordinator, 10 outputs lost at maximum velocity", figure: "J"}]
        - [{case: "NNBC, 10 outputs lost at minimum velocity", figure: "J"}, "<", {case: "no coordinator, 10 outputs lost at minimum velocity", figure: "J"}]
    - claim: "the NNBC is not sensitive to the loss problem (here: ten lost outputs change its J by less than 1 %)"
      source: "Sec. 8.5, Table 8.4"
      expected: fails
      note: "ten lost outputs add to J about what they add without a coordinator (compare the J columns), but the NNBC leaves so small a J that this is a large fraction of it; the seed's NNBC column, far larger, hides it"
      holds_if:
        - [{case: "NNBC, 10 outputs lost at maximum velocity", figure: "J change vs no loss (%)"}, ">", -1.0]
        - [{case: "NNBC, 10 outputs lost at maximum velocity", figure: "J change vs no loss (%)"}, "<", 1.0]
        - [{case: "NNBC, 10 outputs lost at minimum velocity", figure: "J change vs no loss (%)"}, ">", -1.0]
        - [{case: "NNBC, 10 outputs lost at minimum velocity", figure: "J change vs no loss (%)"}, "<", 1.0]
    - claim: "the system performance is improved by adding the KBC for different computing time delays (J with the KBC below J without, every delay the uncoordinated system tolerates)"
      source: "Sec. 8.4, Figs. 8.2-8.4"
      expected: fails
      note: "diagnosis: the KBC's rules read the force predicted one step ahead (d = 1), which a correction cannot reach through a delay of one or more whole samples; at group 2, 10 ms (and group 3, 5 ms), after a first burst against its bounds, its search finds no candidate better than c = 0 and it stops correcting (rms c, J as without the KBC; diagnosis plot), at group 1, 50 ms it pushes against its bounds and drives J far above the uncoordinated one (rms c). Reading the prediction at d = 1 + the whole samples of delay (the variant cases and claims below) removes the failure"
      holds_if:
        - [{case: "KBC, no output loss", figure: "J"}, "<", {case: "no coordinator, no output loss", figure: "J"}]
        - [{case: "KBC, group 1, xi = 20 ms", figure: "J"}, "<", {case: "no coordinator, group 1, xi = 20 ms", figure: "J"}]
        - [{case: "KBC, group 1, xi = 40 ms", figure: "J"}, "<", {case: "no coordinator, group 1, xi = 40 ms", figure: "J"}]
        - [{case: "KBC, group 1, xi = 50 ms", figure: "J"}, "<", {case: "no coordinator, group 1, xi = 50 ms", figure: "J"}]
        - [{case: "KBC, group 2, xi = 0 ms", figure: "J"}, "<", {case: "no coordinator, group 2, xi = 0 ms", figure: "J"}]
        - [{case: "KBC, group 2, xi = 10 ms", figure: "J"}, "<", {case: "no coordinator, group 2, xi = 10 ms", figure: "J"}]
        - [{case: "KBC, group 3, xi = 0 ms", figure: "J"}, "<", {case: "no coordinator, group 3, xi = 0 ms", figure: "J"}]
        - [{case: "KBC, group 3, xi = 5 ms", figure: "J"}, "<", {case: "no coordinator, group 3, xi = 5 ms", figure: "J"}]
    - claim: "the NNBC lowers J at every delay the uncoordinated system tolerates"
      source: "Sec. 8.5, Figs. 8.5-8.7"
      holds_if:
        - [{case: "NNBC, no output loss", figure: "J"}, "<", {case: "no coordinator, no output loss", figure: "J"}]
        - [{case: "NNBC, group 1, xi = 20 ms", figure: "J"}, "<", {case: "no coordinator, group 1, xi = 20 ms", figure: "J"}]
        - [{case: "NNBC, group 1, xi = 40 ms", figure: "J"}, "<", {case: "no coordinator, group 1, xi = 40 ms", figure: "J"}]
        - [{case: "NNBC, group 1, xi = 50 ms", figure: "J"}, "<", {case: "no coordinator, group 1, xi = 50 ms", figure: "J"}]
        - [{case: "NNBC, group 2, xi = 0 ms", figure: "J"}, "<", {case: "no coordinator, group 2, xi = 0 ms", figure: "J"}]
        - [{case: "NNBC, group 2, xi = 10 ms", figure: "J"}, "<", {case: "no coordinator, group 2, xi = 10 ms", figure: "J"}]
        - [{case: "NNBC, group 3, xi = 0 ms", figure: "J"}, "<", {case: "no coordinator, group 3, xi = 0 ms", figure: "J"}]
        - [{case: "NNBC, group 3, xi = 5 ms", figure: "J"}, "<", {case: "no coordinator, group 3, xi = 5 ms", figure: "J"}]
    - claim: "group 1 (Kp 157.90, KD 18.85; bound 53 ms) tolerates a delay of 5 Ts without a coordinator"
      source: "Sec. 8.4, Fig. 8.2"
      runs_through: ["no coordinator, group 1, xi = 50 ms"]
    - claim: "group 2 (Kp 986.96, KD 47.12; bound 21.2 ms) becomes unstable with a delay of two sampling intervals"
      source: "Sec. 8.4, Fig. 8.3"
      expected: fails
      note: "with 20 ms the uncoordinated run does not leave the divergence bound within the 20 s (its J rises, see the figures), so instability is not shown by this run"
      diverges: ["no coordinator, group 2, xi = 20 ms"]
      runs_through: ["no coordinator, group 2, xi = 10 ms"]
    - claim: "group 3 (Kp 3947.84, KD 94.25; bound 10.6 ms) becomes unstable at xi = 7 ms (here: 8 ms diverges, 5 ms does not)"
      source: "Sec. 8.4, Fig. 8.4"
      diverges: ["no coordinator, group 3, xi = 8 ms"]
      runs_through: ["no coordinator, group 3, xi = 5 ms"]
    - claim: "the KBC and the NNBC do not stabilize an unstable two-robot system ('we cannot rely on the KBC if the original system becomes unstable'; here: the delays at which the uncoordinated run diverges)"
      source: "Sec. 8.4, 8.5"
      diverges: ["no coordinator, group 3, xi = 8 ms", "KBC, group 3, xi = 8 ms", "NNBC, group 3, xi = 8 ms"]
    - claim: "the NNBC is more prone to be unstable than the KBC as a result of computing time delay (group 1, 5 Ts: the NNBC diverges where the KBC does not)"
      source: "Sec. 8.5, Figs. 8.2 and 8.5"
      expected: fails
      note: "the other way round here: at 5 Ts the NNBC's J stays near its undelayed value while the KBC's rises far above the uncoordinated one (see the KBC claim's diagnosis)"
      diverges: ["NNBC, group 1, xi = 50 ms"]
      runs_through: ["KBC, group 1, xi = 50 ms"]
    - claim: "the performance of the NNBC is not degraded by the computing delay as long as the system stays stable (groups 2 and 3 at the delays they tolerate; here: J within 10 % of its value without delay)"
      source: "Sec. 8.5, Figs. 8.6-8.7"
      holds_if:
        - [{case: "NNBC, group 2, xi = 10 ms", figure: "J change vs no delay (%)"}, ">", -10.0]
        - [{case: "NNBC, group 3, xi = 5 ms", figure: "J change vs no delay (%)"}, ">", -10.0]
    - claim: "(variant: the KBC's rules read the force predicted at d = 1 + the whole samples of delay) the KBC lowers J under a delay of one or two samples"
      source: "Sec. 8.4, Figs. 8.2-8.3; our variant"
      holds_if:
        - [{case: "KBC reading the force prediction after the delay (d = 2), group 2, xi = 10 ms", figure: J}, "<", {case: "no coordinator, group 2, xi = 10 ms", figure: J}]
        - [{case: "KBC reading the force prediction after the delay (d = 3), group 1, xi = 20 ms", figure: J}, "<", {case: "no coordinator, group 1, xi = 20 ms", figure: J}]
    - claim: "(variant, d = 6 at 5 Ts) reading the prediction after the delay keeps the KBC from driving J up at group 1, 50 ms (here: J within 1 % of the uncoordinated J; the KBC then makes no correction)"
      source: "Sec. 8.4, Fig. 8.2; our variant"
      case: "KBC reading the force prediction after the delay (d = 6), group 1, xi = 50 ms"
      holds_if:
        - ["J change vs no coordinator (%)", ">", -1.0]
        - ["J change vs no coordinator (%)", "<", 1.0]
  plots:
    - title: "J (Eq. 8.24) against the computing delay, gain group 1: no coordinator, KBC, NNBC"
      seed_figure: "Figs. 8.2, 8.5"
      figure: J
      x_label: "computing delay xi [ms]"
      log_y: true
      curves:
        - {label: "no coordinator", cases: ["no coordinator, no output loss", "no coordinator, group 1, xi = 20 ms", "no coordinator, group 1, xi = 40 ms", "no coordinator, group 1, xi = 50 ms"], x: [0, 20, 40, 50]}
        - {label: "KBC", cases: ["KBC, no output loss", "KBC, group 1, xi = 20 ms", "KBC, group 1, xi = 40 ms", "KBC, group 1, xi = 50 ms"], x: [0, 20, 40, 50]}
        - {label: "NNBC", cases: ["NNBC, no output loss", "NNBC, group 1, xi = 20 ms", "NNBC, group 1, xi = 40 ms", "NNBC, group 1, xi = 50 ms"], x: [0, 20, 40, 50]}
    - title: "J (Eq. 8.24) against the computing delay, gain group 2: no coordinator, KBC, NNBC"
      seed_figure: "Figs. 8.3, 8.6"
      figure: J
      x_label: "computing delay xi [ms]"
      log_y: true
      curves:
        - {label: "no coordinator", cases: ["no coordinator, group 2, xi = 0 ms", "no coordinator, group 2, xi = 10 ms", "no coordinator, group 2, xi = 20 ms"], x: [0, 10, 20]}
        - {label: "KBC", cases: ["KBC, group 2, xi = 0 ms", "KBC, group 2, xi = 10 ms", "KBC, group 2, xi = 20 ms"], x: [0, 10, 20]}
        - {label: "NNBC", cases: ["NNBC, group 2, xi = 0 ms", "NNBC, group 2, xi = 10 ms", "NNBC, group 2, xi = 20 ms"], x: [0, 10, 20]}
    - title: "J (Eq. 8.24) against the computing delay, gain group 3: no coordinator, KBC, NNBC"
      seed_figure: "Figs. 8.4, 8.7"
      figure: J
      x_label: "computing delay xi [ms]"
      log_y: true
      curves:
        - {label: "no coordinator", cases: ["no coordinator, group 3, xi = 0 ms", "no coordinator, group 3, xi = 5 ms", "no coordinator, group 3, xi = 8 ms"], x: [0, 5, 8]}
        - {label: "KBC", cases: ["KBC, group 3, xi = 0 ms", "KBC, group 3, xi = 5 ms", "KBC, group 3, xi = 8 ms"], x: [0, 5, 8]}
        - {label: "NNBC", cases: ["NNBC, group 3, xi = 0 ms", "NNBC, group 3, xi = 5 ms", "NNBC, group 3, xi = 8 ms"], x: [0, 5, 8]}
    - title: "internal force under ten lost outputs at maximum and minimum velocity, KBC and NNBC"
      seed_figure: "Tables 8.2, 8.4"
      note: "the seed gives no plot of the loss runs"
      cases: ["KBC, no output loss", "KBC, 10 outputs lost at maximum velocity", "KBC, 10 outputs lost at minimum velocity", "NNBC, no output loss", "NNBC, 10 outputs lost at maximum velocity", "NNBC, 10 outputs lost at minimum velocity"]
      panels: ["servo.f_int[0]", "cdelay.lost"]
      window: [12.0, 19.0]
    - title: "diagnosis: the KBC under a one-sample delay (group 2, 10 ms) reading the force prediction at d = 1 (as the seed) and at d = 2; X internal force and arm 1's X correction"
      cases: ["KBC, group 2, xi = 0 ms", "KBC, group 2, xi = 10 ms", "KBC reading the force prediction after the delay (d = 2), group 2, xi = 10 ms"]
      panels: ["servo.f_int[0]", "kbc.c[0]"]
      window: [2.0, 12.0]
    - title: "diagnosis: the KBC at 5 Ts (group 1, 50 ms), d = 1 and d = 6: X internal force and arm 1's X correction"
      cases: ["no coordinator, group 1, xi = 50 ms", "KBC, group 1, xi = 50 ms", "KBC reading the force prediction after the delay (d = 6), group 1, xi = 50 ms"]
      panels: ["servo.f_int[0]", "kbc.c[0]"]
      window: [2.0, 12.0]
