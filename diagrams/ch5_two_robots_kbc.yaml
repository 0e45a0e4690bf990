name: ch5_two_robots_kbc
description: >
  Seed Ch. 5.5 (Table 5.1, Figs. 5.6-5.7): two 2-link arms (Table 3.1) rigidly holding a 5 kg
  object, each under its own computed-torque servo (parts/two_arm_servo.yaml: inverse kinematics
  of the object's desired trajectory, Eq. 5.6 with the exact single-arm model, Table 8.1 group 1
  gains Kp 157.90, KD 18.85, Ts 10 ms). Three copies of the same servo level run side by side:
  'plain' without a coordinator, 'arms' under the knowledge-based coordinator (kbc_multi) with the
  neural predictor of Sec. 5.5, and 'arms_p' under the same coordinator with a perfect predictor
  (the exact chain model; root torques from the servos 'root1'/'root2' fed with the uncorrected
  accelerations). The KBC changes only the desired end-effector accelerations, one arm at a time
  (steps 1-9 of Sec. 5.3, two rounds), principal output the internal force (f1 - f2)/2, desired 0.
  The neural KBC corrects the X accelerations only, as the seed's text says ("the internal force
  error in [Y] is small enough not to require the KBC"); its Table 5.1 still shows the Y internal
  force falling (0.92 -> 0.50 N) and the Y external-force error barely moving, which is what an
  X-only KBC does here (the arms' Cartesian inertias couple X and Y); correcting Y as well with
  the neural predictor disturbs the Y external force (reproduce case "X and Y"). The perfect
  predictor corrects both.
  Not given by the seed and chosen here: bases 2 m apart; the object at height 1 m moving
  x 0.5 -> 1.5 m in 5 s and back (cycloidal), the 10 s cycle three times (the tables' equal
  windows 2-3 imply repetition); the arms start at rest on the path (elbow branches -1/+1 of
  Sec. 7.7); RK4 with 1 ms substeps; the search of Sec. 8.3's example (a0 = -5, b0 = 5,
  c0 = 0, K = 0.5, delta = 0.001 m/s^2, so at most 13 iterations per search by Eq. 8.23)
  with tolerance epsilon = 0.05 N; the search direction of each arm from the sign of
  d f_I / d c computed from the chain's equations at x = 0.5, 1.0, 1.5 m (arm 1 +1, arm 2 -1
  in X and Y); the predictor's training: a 3 s warm-up with white excitation (std 0.5 m/s^2
  on every corrected element) before the KBC starts at t = 3 s, then on-line updating
  (Ch. 4's 'updating' mode, stored-activation gradient, gains 1.0, initial weights
  Uniform(-0.5, 0.5) seed 0, input ranges P 0..2 m and P'' -5..5 m/s^2, force ranges
  X -40..40 N, Y -10..60 N), 5 hidden nodes of size 2, horizon 3, the KBC using d = 1.
  The warm-up excitation turns out unnecessary here (reproduce case "no warm-up excitation"):
  the updating network learns the force's dependence on the corrections from the KBC's own
  corrections; either way the KBC's first decisions hit the search bounds for ~0.5 s, so window 1
  is worse than without the KBC. The force the plant reports at a sample is the one just after that sample's torque is
  applied; the predictor's node 1 predicts exactly that force (the seed's f(k+1|k) is the force
  at the end of the same hold interval). Window 1 contains the warm-up and the KBC's start-up
  transient. The default run is the whole 30 s experiment on the CasADi VM (jit off: a C
  compile of this step function costs more than the run).
simulation:
  duration: 30.0
  max_step: 0.001
  jit: "off"
blocks:
  traj: {type: move, start: [0.5, 1.0], end: [1.5, 1.0], t0: 0.0, t1: 5.0, repeat_period: 10.0,
         sample_time: 0.01, unit: m}
  zero: {type: constant, value: [0.0, 0.0]}
  fs: {type: force_sharing, mass: 5.0, sample_time: 0.01}
  # servo level without a coordinator
  plain: {type: diagram, file: parts/two_arm_servo.yaml, set: {chain.mass: 5.0}}
  # servo level under the KBC with the neural predictor of Sec. 5.5
  arms: {type: diagram, file: parts/two_arm_servo.yaml, set: {chain.mass: 5.0}}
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
  # servo level under the KBC with a perfect predictor
  arms_p: {type: diagram, file: parts/two_arm_servo.yaml, set: {chain.mass: 5.0}}
  ik0: {type: object_trajectory_ik, sample_time: 0.01, base_distance: 2.0, elbow1: -1, elbow2: 1}
  root1: {type: computed_torque, sample_time: 0.01, kp: 157.90, kd: 18.85}
  root2: {type: computed_torque, sample_time: 0.01, kp: 157.90, kd: 18.85}
  kbc_p:
    type: kbc_multi
    sample_time: 0.01
    predictor: perfect
    mass: 5.0
    a0: -5.0
    b0: 5.0
    K: 0.5
    delta: 0.001
    epsilon: 0.05
    max_rounds: 2
    sign_points: [[0.5, 1.0], [1.0, 1.0], [1.5, 1.0]]
connections:
  - traj.y -> plain.p_d, arms.p_d, arms_p.p_d, ik0.p, kbc.p1_d, kbc.p2_d
  - traj.dy -> plain.v_d, arms.v_d, arms_p.v_d, ik0.v
  - traj.ddy -> plain.a1_d, plain.a2_d, fs.a, ik0.a, kbc.a1_d, kbc.a2_d, kbc_p.a1_d, kbc_p.a2_d
  - zero.y -> plain.tau_c1, plain.tau_c2, arms.tau_c1, arms.tau_c2, arms_p.tau_c1, arms_p.tau_c2
  - arms.f1 -> kbc.f1
  - arms.f2 -> kbc.f2
  - kbc.a1_dm -> arms.a1_d
  - kbc.a2_dm -> arms.a2_d
  - ik0.qd1 -> root1.qd, kbc_p.qd1
  - ik0.dqd1 -> root1.dqd
  - ik0.ddqd1 -> root1.ddqd
  - ik0.qd2 -> root2.qd, kbc_p.qd2
  - ik0.dqd2 -> root2.dqd
  - ik0.ddqd2 -> root2.ddqd
  - arms_p.q1 -> root1.q, kbc_p.q1
  - arms_p.dq1 -> root1.dq, kbc_p.dq1
  - arms_p.q2 -> root2.q, kbc_p.q2
  - arms_p.dq2 -> root2.dq, kbc_p.dq2
  - root1.tau -> kbc_p.tau0_1
  - root2.tau -> kbc_p.tau0_2
  - kbc_p.a1_dm -> arms_p.a1_d
  - kbc_p.a2_dm -> arms_p.a2_d
log: [traj.y, traj.ddy, fs.f_d,
      plain.f_int, plain.f_ext, plain.p, plain.residual, plain.qd1, plain.qd2,
      arms.f_int, arms.f_ext, arms.p, arms.residual, arms.qd1, arms.qd2,
      arms_p.f_int, arms_p.f_ext, arms_p.p, arms_p.residual,
      kbc.c, kbc.excitation, kbc.f_int_hat, kbc.f_int_hat0, kbc.iterations, kbc.iterations_max, kbc.status,
      kbc.a1_dm, kbc.a2_dm,
      kbc_p.c, kbc_p.f_int_hat, kbc_p.iterations, kbc_p.iterations_max, kbc_p.status]
metrics:
  # Table 5.1 windows: samples 0-1000, 1001-2000, 2001-3000 (here [0, 1000), [1000, 2000), [2000, 3000))
  - {name: fint_x_plain, kind: rmse, signal: "plain.f_int[0]", unit: samples, sample_time: 0.01, windows: [[0, 1000], [1000, 2000], [2000, 3000]]}
  - {name: fint_y_plain, kind: rmse, signal: "plain.f_int[1]", unit: samples, sample_time: 0.01, windows: [[0, 1000], [1000, 2000], [2000, 3000]]}
  - {name: fext_x_plain, kind: rmse, signal: "plain.f_ext[0]", reference: "fs.f_d[0]", unit: samples, sample_time: 0.01, windows: [[0, 1000], [1000, 2000], [2000, 3000]]}
  - {name: fext_y_plain, kind: rmse, signal: "plain.f_ext[1]", reference: "fs.f_d[1]", unit: samples, sample_time: 0.01, windows: [[0, 1000], [1000, 2000], [2000, 3000]]}
  - {name: pos_x_plain, kind: rmse, signal: "plain.p[0]", reference: "traj.y[0]", unit: samples, sample_time: 0.01, windows: [[0, 1000], [1000, 2000], [2000, 3000]]}
  - {name: pos_y_plain, kind: rmse, signal: "plain.p[1]", reference: "traj.y[1]", unit: samples, sample_time: 0.01, windows: [[0, 1000], [1000, 2000], [2000, 3000]]}
  - {name: fint_x_kbc, kind: rmse, signal: "arms.f_int[0]", unit: samples, sample_time: 0.01, windows: [[0, 1000], [1000, 2000], [2000, 3000]]}
  - {name: fint_y_kbc, kind: rmse, signal: "arms.f_int[1]", unit: samples, sample_time: 0.01, windows: [[0, 1000], [1000, 2000], [2000, 3000]]}
  - {name: fext_x_kbc, kind: rmse, signal: "arms.f_ext[0]", reference: "fs.f_d[0]", unit: samples, sample_time: 0.01, windows: [[0, 1000], [1000, 2000], [2000, 3000]]}
  - {name: fext_y_kbc, kind: rmse, signal: "arms.f_ext[1]", reference: "fs.f_d[1]", unit: samples, sample_time: 0.01, windows: [[0, 1000], [1000, 2000], [2000, 3000]]}
  - {name: pos_x_kbc, kind: rmse, signal: "arms.p[0]", reference: "traj.y[0]", unit: samples, sample_time: 0.01, windows: [[0, 1000], [1000, 2000], [2000, 3000]]}
  - {name: pos_y_kbc, kind: rmse, signal: "arms.p[1]", reference: "traj.y[1]", unit: samples, sample_time: 0.01, windows: [[0, 1000], [1000, 2000], [2000, 3000]]}
  - {name: fint_x_perfect, kind: rmse, signal: "arms_p.f_int[0]", unit: samples, sample_time: 0.01, windows: [[0, 1000], [1000, 2000], [2000, 3000]]}
  - {name: fint_y_perfect, kind: rmse, signal: "arms_p.f_int[1]", unit: samples, sample_time: 0.01, windows: [[0, 1000], [1000, 2000], [2000, 3000]]}
  - {name: fext_x_perfect, kind: rmse, signal: "arms_p.f_ext[0]", reference: "fs.f_d[0]", unit: samples, sample_time: 0.01, windows: [[0, 1000], [1000, 2000], [2000, 3000]]}
  - {name: pos_x_perfect, kind: rmse, signal: "arms_p.p[0]", reference: "traj.y[0]", unit: samples, sample_time: 0.01, windows: [[0, 1000], [1000, 2000], [2000, 3000]]}
  - {name: pos_y_perfect, kind: rmse, signal: "arms_p.p[1]", reference: "traj.y[1]", unit: samples, sample_time: 0.01, windows: [[0, 1000], [1000, 2000], [2000, 3000]]}
  - {name: c_rms_kbc, kind: rmse, signal: kbc.c, unit: samples, sample_time: 0.01, windows: [[1000, 3000]]}
  - {name: iterations_max_kbc, kind: max_abs, signal: kbc.iterations_max}
  - {name: iterations_max_perfect, kind: max_abs, signal: kbc_p.iterations_max}
  - {name: iterations_mean_kbc, kind: mean, signal: kbc.iterations, unit: samples, sample_time: 0.01, windows: [[1000, 3000]]}
  - {name: residual_max_kbc, kind: max_abs, signal: arms.residual}
reproduce:
  experiment: "Ch. 5.5 two robots holding a 5 kg object: KBC (seed Table 5.1, Figs. 5.6-5.7)"
  cases:
    - label: "without KBC"
      figures:
        - {metric: fint_x_plain, index: 0, label: "f_I,x RMS 0-1000 (N)", seed: 9.58447, source: "Table 5.1"}
        - {metric: fint_x_plain, index: 1, label: "f_I,x RMS 1001-2000 (N)", seed: 9.57130, source: "Table 5.1"}
        - {metric: fint_x_plain, index: 2, label: "f_I,x RMS 2001-3000 (N)", seed: 9.57097, source: "Table 5.1"}
        - {metric: fint_y_plain, index: 0, label: "f_I,y RMS 0-1000 (N)", seed: 0.93141, source: "Table 5.1"}
        - {metric: fint_y_plain, index: 1, label: "f_I,y RMS 1001-2000 (N)", seed: 0.92339, source: "Table 5.1"}
        - {metric: fint_y_plain, index: 2, label: "f_I,y RMS 2001-3000 (N)", seed: 0.92339, source: "Table 5.1"}
        - {metric: fext_x_plain, index: 0, label: "f_ext,x error RMS 0-1000 (N)", seed: 0.72359, source: "Table 5.1"}
        - {metric: fext_x_plain, index: 1, label: "f_ext,x error RMS 1001-2000 (N)", seed: 0.34883, source: "Table 5.1"}
        - {metric: fext_x_plain, index: 2, label: "f_ext,x error RMS 2001-3000 (N)", seed: 0.34883, source: "Table 5.1"}
        - {metric: fext_y_plain, index: 0, label: "f_ext,y error RMS 0-1000 (N)", seed: 2.54853, source: "Table 5.1", note: "the start from rest with the object's weight not yet carried"}
        - {metric: fext_y_plain, index: 1, label: "f_ext,y error RMS 1001-2000 (N)", seed: 0.01436, source: "Table 5.1"}
        - {metric: fext_y_plain, index: 2, label: "f_ext,y error RMS 2001-3000 (N)", seed: 0.01436, source: "Table 5.1"}
        - {metric: pos_x_plain, index: 0, label: "x error RMS 0-1000 (m)", seed: 0.03509, source: "Table 5.1", note: "not reproduced by any case of this diagram"}
        - {metric: pos_x_plain, index: 1, label: "x error RMS 1001-2000 (m)", seed: 0.03509, source: "Table 5.1"}
        - {metric: pos_x_plain, index: 2, label: "x error RMS 2001-3000 (m)", seed: 0.03509, source: "Table 5.1"}
        - {metric: pos_y_plain, index: 0, label: "y error RMS 0-1000 (m)", seed: 0.05733, source: "Table 5.1"}
        - {metric: pos_y_plain, index: 1, label: "y error RMS 1001-2000 (m)", seed: 0.05759, source: "Table 5.1"}
        - {metric: pos_y_plain, index: 2, label: "y error RMS 2001-3000 (m)", seed: 0.05759, source: "Table 5.1"}
    - label: "KBC, neural predictor of Sec. 5.5 (3 s warm-up)"
      figures:
        - {metric: fint_x_kbc, index: 0, label: "f_I,x RMS 0-1000 (N)", seed: 3.85020, source: "Table 5.1", note: "warm-up excitation and start-up transient"}
        - {metric: fint_x_kbc, index: 1, label: "f_I,x RMS 1001-2000 (N)", seed: 3.53340, source: "Table 5.1"}
        - {metric: fint_x_kbc, index: 2, label: "f_I,x RMS 2001-3000 (N)", seed: 3.53688, source: "Table 5.1", note: "seed: 63 % below the uncoordinated run"}
        - {metric: fint_y_kbc, index: 0, label: "f_I,y RMS 0-1000 (N)", seed: 0.53177, source: "Table 5.1"}
        - {metric: fint_y_kbc, index: 1, label: "f_I,y RMS 1001-2000 (N)", seed: 0.49949, source: "Table 5.1"}
        - {metric: fint_y_kbc, index: 2, label: "f_I,y RMS 2001-3000 (N)", seed: 0.49956, source: "Table 5.1"}
        - {metric: fext_x_kbc, index: 0, label: "f_ext,x error RMS 0-1000 (N)", seed: 0.95822, source: "Table 5.1"}
        - {metric: fext_x_kbc, index: 1, label: "f_ext,x error RMS 1001-2000 (N)", seed: 0.70199, source: "Table 5.1"}
        - {metric: fext_x_kbc, index: 2, label: "f_ext,x error RMS 2001-3000 (N)", seed: 0.70346, source: "Table 5.1"}
        - {metric: fext_y_kbc, index: 0, label: "f_ext,y error RMS 0-1000 (N)", seed: 2.54345, source: "Table 5.1"}
        - {metric: fext_y_kbc, index: 1, label: "f_ext,y error RMS 1001-2000 (N)", seed: 0.03345, source: "Table 5.1"}
        - {metric: fext_y_kbc, index: 2, label: "f_ext,y error RMS 2001-3000 (N)", seed: 0.03355, source: "Table 5.1"}
        - {metric: pos_x_kbc, index: 0, label: "x error RMS 0-1000 (m)", seed: 0.03529, source: "Table 5.1"}
        - {metric: pos_x_kbc, index: 1, label: "x error RMS 1001-2000 (m)", seed: 0.03530, source: "Table 5.1"}
        - {metric: pos_x_kbc, index: 2, label: "x error RMS 2001-3000 (m)", seed: 0.03530, source: "Table 5.1"}
        - {metric: pos_y_kbc, index: 0, label: "y error RMS 0-1000 (m)", seed: 0.05784, source: "Table 5.1"}
        - {metric: pos_y_kbc, index: 1, label: "y error RMS 1001-2000 (m)", seed: 0.05813, source: "Table 5.1"}
        - {metric: pos_y_kbc, index: 2, label: "y error RMS 2001-3000 (m)", seed: 0.05813, source: "Table 5.1"}
        - {metric: fint_x_kbc, index: 2, relative_to: "KBC idle (coordinator never starts), same servo level", label: "f_I,x reduction 2001-3000 (%)", seed: 63, source: "Sec. 5.5 text"}
        - {metric: fext_x_kbc, index: 2, relative_to: "KBC idle (coordinator never starts), same servo level", label: "f_ext,x error reduction 2001-3000 (%)"}
        - {metric: fext_y_kbc, index: 2, relative_to: "KBC idle (coordinator never starts), same servo level", label: "f_ext,y error reduction 2001-3000 (%)"}
        - {metric: pos_x_kbc, index: 2, relative_to: "KBC idle (coordinator never starts), same servo level", label: "x error reduction 2001-3000 (%)"}
        - {metric: pos_y_kbc, index: 2, relative_to: "KBC idle (coordinator never starts), same servo level", label: "y error reduction 2001-3000 (%)"}
        - {metric: iterations_max_kbc, label: "most iterations of one search", note: "Eq. 8.23: 13 from c0 = 0; 14 for a later round's off-centre root"}
        - {metric: iterations_mean_kbc, label: "tree iterations per sample, mean 1001-3000"}
    - label: "KBC, perfect predictor (exact chain model)"
      figures:
        - {metric: fint_x_perfect, index: 0, label: "f_I,x RMS 0-1000 (N)"}
        - {metric: fint_x_perfect, index: 1, label: "f_I,x RMS 1001-2000 (N)"}
        - {metric: fint_x_perfect, index: 2, label: "f_I,x RMS 2001-3000 (N)"}
        - {metric: fint_y_perfect, index: 2, label: "f_I,y RMS 2001-3000 (N)"}
        - {metric: fext_x_perfect, index: 2, label: "f_ext,x error RMS 2001-3000 (N)"}
        - {metric: pos_x_perfect, index: 2, label: "x error RMS 2001-3000 (m)"}
        - {metric: pos_y_perfect, index: 2, label: "y error RMS 2001-3000 (m)"}
        - {metric: iterations_max_perfect, label: "most iterations of one search"}
    - label: "KBC idle (coordinator never starts), same servo level"
      set: {kbc.start_time: 1.0e6, kbc.excitation_std: 0.0}
      note: "the coordinated copy 'arms' with c = 0: the base of the KBC's reductions below"
      figures:
        - {metric: fint_x_kbc, index: 2, label: "f_I,x RMS 2001-3000 (N)", note: "equals 'without KBC'"}
        - {metric: fext_x_kbc, index: 2, label: "f_ext,x error RMS 2001-3000 (N)"}
        - {metric: fext_y_kbc, index: 2, label: "f_ext,y error RMS 2001-3000 (N)"}
        - {metric: pos_x_kbc, index: 2, label: "x error RMS 2001-3000 (m)"}
        - {metric: pos_y_kbc, index: 2, label: "y error RMS 2001-3000 (m)"}
    - label: "KBC (NN), slower learning: predictor gains 0.5"
      set: {kbc.nn_eta: 0.5, kbc.nn_eta1: 0.5}
      figures:
        - {metric: fint_x_kbc, index: 1, label: "f_I,x RMS 1001-2000 (N)", seed: 3.53340, source: "Table 5.1"}
        - {metric: fint_x_kbc, index: 2, label: "f_I,x RMS 2001-3000 (N)", seed: 3.53688, source: "Table 5.1"}
    - label: "KBC (NN), no warm-up excitation"
      set: {kbc.excitation_std: 0.0}
      figures:
        - {metric: fint_x_kbc, index: 0, label: "f_I,x RMS 0-1000 (N)", seed: 3.85020, source: "Table 5.1"}
        - {metric: fint_x_kbc, index: 2, label: "f_I,x RMS 2001-3000 (N)", seed: 3.53688, source: "Table 5.1"}
    - label: "KBC (NN), X and Y corrected"
      set: {kbc.axes: xy}
      figures:
        - {metric: fint_x_kbc, index: 2, label: "f_I,x RMS 2001-3000 (N)", seed: 3.53688, source: "Table 5.1"}
        - {metric: fint_y_kbc, index: 2, label: "f_I,y RMS 2001-3000 (N)", seed: 0.49956, source: "Table 5.1"}
        - {metric: fext_y_kbc, index: 2, label: "f_ext,y error RMS 2001-3000 (N)", seed: 0.03355, source: "Table 5.1"}
        - {metric: pos_y_kbc, index: 2, label: "y error RMS 2001-3000 (m)", seed: 0.05813, source: "Table 5.1"}
    - label: "KBC (NN), arm 2 modified first"
      set: {kbc.arm_order: "21"}
      figures:
        - {metric: fint_x_kbc, index: 2, label: "f_I,x RMS 2001-3000 (N)", seed: 3.53688, source: "Table 5.1"}
        - {metric: fext_x_kbc, index: 2, label: "f_ext,x error RMS 2001-3000 (N)", seed: 0.70346, source: "Table 5.1"}
    - label: "KBC (NN), search directions reversed (not the chain's signs)"
      set: {kbc.signs: [-1, -1, 1, 1]}
      figures:
        - {metric: fint_x_kbc, index: 2, label: "f_I,x RMS 2001-3000 (N)", note: "the rules push the wrong way; the best-c rule keeps c = 0, as without KBC"}
  claims:
    - claim: "after adding the KBC, the RMS internal force in X is reduced (Fig. 5.7, Table 5.1 samples 1001-3000)"
      source: "Sec. 5.5, Table 5.1"
      case: "KBC, neural predictor of Sec. 5.5 (3 s warm-up)"
      holds_if:
        - ["f_I,x RMS 1001-2000 (N)", "<", {case: "without KBC", figure: "f_I,x RMS 1001-2000 (N)"}]
        - ["f_I,x RMS 2001-3000 (N)", "<", {case: "without KBC", figure: "f_I,x RMS 2001-3000 (N)"}]
    - claim: "the RMS internal force in X is reduced by 63 % (here: at least 63 %, samples 2001-3000)"
      source: "Sec. 5.5, Sec. 5.6"
      case: "KBC, neural predictor of Sec. 5.5 (3 s warm-up)"
      holds_if: [["f_I,x reduction 2001-3000 (%)", ">=", 63.0]]
    - claim: "the KBC lowers the X internal force already in samples 0-1000 (Table 5.1: 9.58 -> 3.85 N)"
      expected: fails
      source: "Table 5.1"
      case: "KBC, neural predictor of Sec. 5.5 (3 s warm-up)"
      holds_if: [["f_I,x RMS 0-1000 (N)", "<", {case: "without KBC", figure: "f_I,x RMS 0-1000 (N)"}]]
      note: "window 1 holds our 3 s warm-up (excitation, c = 0) and the KBC's start-up at 3 s, whose first decisions hit the search bounds (plot: internal force in X, kbc.c): {{f_I,x RMS 0-1000 (N)}} N against {{without KBC | f_I,x RMS 0-1000 (N)}} N without the KBC"
    - claim: "the position tracking error is kept almost the same as without the KBC (here: at most 10 % worse, samples 2001-3000)"
      expected: fails
      source: "Sec. 5.5, Table 5.1"
      case: "KBC, neural predictor of Sec. 5.5 (3 s warm-up)"
      holds_if:
        - ["x error reduction 2001-3000 (%)", ">", -10.0]
        - ["y error reduction 2001-3000 (%)", ">", -10.0]
      note: "our uncoordinated X error is {{KBC idle (coordinator never starts), same servo level | x error RMS 2001-3000 (m)}} m (the seed's 0.035 m is not reproduced), so the KBC's extra X error (to {{x error RMS 2001-3000 (m)}} m) is a large relative change"
    - claim: "the external force error is kept almost the same as without the KBC (here: at most 10 % worse, samples 2001-3000)"
      expected: fails
      source: "Sec. 5.5, Table 5.1"
      case: "KBC, neural predictor of Sec. 5.5 (3 s warm-up)"
      holds_if:
        - ["f_ext,x error reduction 2001-3000 (%)", ">", -10.0]
        - ["f_ext,y error reduction 2001-3000 (%)", ">", -10.0]
      note: "the seed's own Table 5.1 fails this reading too: its X external-force error doubles (0.349 -> 0.703 N), Y grows 0.014 -> 0.034 N"
    - claim: "with no motion in Y the internal force in Y is small enough not to require the KBC (here: without the KBC it is below the X internal force, with and without the KBC in X, as in Table 5.1: 0.92 < 9.57 and 0.92 < 3.54 N)"
      expected: fails
      source: "Sec. 5.5, Table 5.1"
      compares: ["without KBC", "KBC, neural predictor of Sec. 5.5 (3 s warm-up)"]
      holds_if:
        - [{case: "without KBC", figure: "f_I,y RMS 2001-3000 (N)"}, "<", {case: "without KBC", figure: "f_I,x RMS 2001-3000 (N)"}]
        - [{case: "without KBC", figure: "f_I,y RMS 2001-3000 (N)"}, "<", {case: "KBC, neural predictor of Sec. 5.5 (3 s warm-up)", figure: "f_I,x RMS 2001-3000 (N)"}]
      note: "the uncoordinated Y force ({{without KBC | f_I,y RMS 2001-3000 (N)}} N) is an order below the uncoordinated X force ({{without KBC | f_I,x RMS 2001-3000 (N)}} N), but our KBC leaves only {{KBC, neural predictor of Sec. 5.5 (3 s warm-up) | f_I,x RMS 2001-3000 (N)}} N in X (the seed: 3.54 N), so measured by what the KBC reaches in X the Y force is no longer negligible (plot: one steady cycle, X and Y)"
    - claim: "the X-only KBC also lowers the Y internal force (Table 5.1: 0.92 -> 0.50 N)"
      source: "Table 5.1"
      case: "KBC, neural predictor of Sec. 5.5 (3 s warm-up)"
      holds_if: [["f_I,y RMS 2001-3000 (N)", "<", {case: "without KBC", figure: "f_I,y RMS 2001-3000 (N)"}]]
  plots:
    - title: "internal force in X without and with the KBC (neural and perfect predictor)"
      seed_figure: "Figs. 5.6-5.7"
      cases: ["without KBC"]
      panels: [["plain.f_int[0]", "arms.f_int[0]"], ["arms_p.f_int[0]"], ["kbc.c[0]", "kbc.c[2]"]]
    - title: "one steady cycle (samples 2001-3000): internal force in X and Y, and the X force the neural KBC predicted"
      seed_figure: "Fig. 5.7"
      cases: ["without KBC"]
      panels: [["plain.f_int[0]", "arms.f_int[0]"], ["plain.f_int[1]", "arms.f_int[1]"], ["kbc.f_int_hat[0]", "arms.f_int[0]"]]
      window: [20.0, 30.0]
