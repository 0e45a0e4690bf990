name: ch7_two_robots_nnbc
description: >
  Seed Ch. 7.6-7.7 (Fig. 7.12, Tables 7.1 and 7.2): two 2-link arms (Table 3.1) holding a
  point object of 5 kg (or 10 kg), each under its own computed-torque servo (Eq. 7.25) with the
  exact single-arm model, coordinated by the NN-based coordinator: a vector-node perceptron
  with the four INPUT nodes q, F, F_d, tau (size 4 each), 15 HIDDEN nodes (20 for 10 kg) and
  one OUTPUT node tau_c (size 4) added to the servo torques, trained on line with the force
  errors F_d - F through the direction matrix D; sigma = diag(0.5, 0.5), f_b = 0, Ts = 10 ms.
  The servo level (inverse kinematics, servos, closed chain) is parts/two_arm_servo.yaml.
  Chosen here, because the seed gives none of it: bases 2 m apart; the object at height 1 m
  moving in X from 0.5 m to 1.5 m in 5 s and back (cycloidal profile: zero velocity and
  acceleration at both ends), the 10 s cycle repeated (the tables' equal windows 2 and 3 imply
  repetition), both arms forming an L at mid-stroke (elbow branches -1 / +1 for the joint
  ranges of Sec. 7.7); servo gains of Table 8.1 group 1 (Kp 157.90, KD 18.85); RK4 with 1 ms
  substeps; g = 9.81 m/s^2. This configuration reproduces the seed's uncoordinated internal
  force (Tables 7.1/7.2 windows 2-3) and Y position error; the seed's X position error (0.037 m)
  is not reproduced (ours is ~3 mm for 5 kg). NNBC choices: HIDDEN node size 4; input scaling
  q in (-pi, pi) rad, forces in (-200, 200) N, torques in (-400, 400) N m; output range
  tau_c in (-50, 50) N m; all four learning gains 0.001 per N of force error; initial weights
  Uniform(-0.1, 0.1) (seed 0); the coordinator's output at hit k is its forward pass of hit
  k - 1 (it cannot feed through: the forces depend on its own torques at the same instant).
  Direction matrix and training signal: the default direction is internal, D = [[J1, -J2],
  [-J1, J2]] / l at the current joint angles (l = 1 m, the mean link length): the torques
  [J1^T; -J2^T] g change f1 by +g and f2 by -g and move nothing (the chain's A X = B at any
  configuration and mass), so D^T (F_d - F) is the Newton step for the internal-force error
  within the torques that act on the internal force alone. The force errors cannot see a
  torque that pushes the object (the servos absorb it by deflecting; f1 + f2 = m (P'' + g)
  whatever the sag), so whatever push the initial weights or the network's generalisation
  over the stroke put into tau_c is never unlearned and the object's Y error moves with it
  (it differs with the weight seed, see the cases with push_penalty 0, and drifts slowly in
  longer runs); the training signal therefore also drives the coordinator's own push
  (I - P_I) tau_c (P_I the orthogonal projector on the columns of [J1^T; -J2^T]) to zero, with
  weight push_penalty = 0.1 N per N m (0 is the seed's step C alone). The seed's printed D
  repeats rows 1-2 in rows 3-4, so its training signal sees only the external-force error and
  it cannot lower the internal force; rows 3-4 negated is a possible print slip (then only the
  internal-force error trains; it ends up carrying the object, through a push that also lowers
  the internal force near the stroke ends, where the arms' stiffnesses differ). The reproduce
  cases also show derived_fixed (signs of dF/dtau_c at mid-stroke, the previous default),
  derived_current (those signs at the current configuration) and sensitivity (the values of
  dF/dtau_c there): without the push term their pushes make the object sag further; with it
  derived_fixed meets the issue's bars too. Every run (the default too) is 30 s, 3,000 samples,
  because the metrics use the seed's windows of samples 0-1000, 1001-2000, 2001-3000 (the
  compiled run takes well under a second; compilation dominates); the RMS figures are of the
  errors f_I - f_Id (f_Id = 0 here), f - f_d (f_d = m (P_d'' + g)) and P - P_d. The seed's
  reductions (Sec. 7.7 text) are 94.6 % for 5 kg, = 1 - with/without of window 2 of Table 7.1,
  and 89.8 % for 10 kg, which Table 7.2 does not give (its windows 2 and 3 give 88.2 % and 88.5 %).
  The object mass is set in three blocks (servo/chain.mass, forces.mass, nnbc.mass): change
  them together.
simulation:
  duration: 30.0
  max_step: 0.001
blocks:
  trajectory: {type: move, start: [0.5, 1.0], end: [1.5, 1.0], t1: 5.0, repeat_period: 10.0,
               profile: cycloidal, unit: m, sample_time: 0.01}
  forces: {type: force_sharing, mass: 5.0, sigma: [0.5, 0.5], f_b: [0.0, 0.0], sample_time: 0.01}
  servo: {type: diagram, file: parts/two_arm_servo.yaml}
  nnbc:
    type: nnbc
    sample_time: 0.01
    enabled: true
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
connections:
  - trajectory.y -> servo.p_d
  - trajectory.dy -> servo.v_d
  - trajectory.ddy -> servo.a1_d, servo.a2_d, forces.a
  - nnbc.tau_c1 -> servo.tau_c1
  - nnbc.tau_c2 -> servo.tau_c2
  - servo.q1 -> nnbc.q1
  - servo.q2 -> nnbc.q2
  - servo.f1 -> nnbc.f1
  - servo.f2 -> nnbc.f2
  - forces.f1d -> nnbc.f1d
  - forces.f2d -> nnbc.f2d
  - servo.tau1 -> nnbc.tau1
  - servo.tau2 -> nnbc.tau2
log: [trajectory.y, trajectory.dy, trajectory.ddy, servo.p, servo.v, servo.a, servo.q1, servo.q2,
      servo.qd1, servo.qd2, servo.f1, servo.f2, servo.f_int, servo.f_ext, forces.f_d, forces.f_Id,
      servo.residual, servo.tau1, servo.tau2, servo.tau_p1, servo.tau_p2, nnbc.tau_c]
metrics:
  - {name: f_int_x, kind: rmse, signal: "servo.f_int[0]", reference: "forces.f_Id[0]", unit: samples,
     windows: [[0, 1001], [1001, 2001], [2001, 3001]]}
  - {name: f_int_y, kind: rmse, signal: "servo.f_int[1]", reference: "forces.f_Id[1]", unit: samples,
     windows: [[0, 1001], [1001, 2001], [2001, 3001]]}
  - {name: f_ext_x, kind: rmse, signal: "servo.f_ext[0]", reference: "forces.f_d[0]", unit: samples,
     windows: [[0, 1001], [1001, 2001], [2001, 3001]]}
  - {name: f_ext_y, kind: rmse, signal: "servo.f_ext[1]", reference: "forces.f_d[1]", unit: samples,
     windows: [[0, 1001], [1001, 2001], [2001, 3001]]}
  - {name: pos_x, kind: rmse, signal: "servo.p[0]", reference: "trajectory.y[0]", unit: samples,
     windows: [[0, 1001], [1001, 2001], [2001, 3001]]}
  - {name: pos_y, kind: rmse, signal: "servo.p[1]", reference: "trajectory.y[1]", unit: samples,
     windows: [[0, 1001], [1001, 2001], [2001, 3001]]}
  - {name: residual_x_max, kind: max_abs, signal: "servo.residual[0]"}
  - {name: residual_y_max, kind: max_abs, signal: "servo.residual[1]"}
  - {name: tau_c_max, kind: max_abs, signal: "nnbc.tau_c"}
reproduce:
  experiment: "Ch. 7.7 two robots holding an object: NNBC (seed Tables 7.1, 7.2, Figs. 7.13-7.16)"
  cases:
    - label: "5 kg, without the NNBC"
      set: {nnbc.enabled: false}
      figures:
        - {metric: f_int_x, index: 0, seed: 9.58411, source: "Table 7.1"}
        - {metric: f_int_x, index: 1, seed: 9.57103, source: "Table 7.1"}
        - {metric: f_int_x, index: 2, seed: 9.57048, source: "Table 7.1"}
        - {metric: f_int_y, index: 0, seed: 0.93142, source: "Table 7.1"}
        - {metric: f_int_y, index: 1, seed: 0.92337, source: "Table 7.1"}
        - {metric: f_int_y, index: 2, seed: 0.92337, source: "Table 7.1"}
        - {metric: f_ext_x, index: 0, seed: 0.72164, source: "Table 7.1"}
        - {metric: f_ext_x, index: 1, seed: 0.34370, source: "Table 7.1"}
        - {metric: f_ext_x, index: 2, seed: 0.34370, source: "Table 7.1"}
        - {metric: f_ext_y, index: 0, seed: 2.54845, source: "Table 7.1"}
        - {metric: f_ext_y, index: 1, seed: 0.01436, source: "Table 7.1"}
        - {metric: f_ext_y, index: 2, seed: 0.01436, source: "Table 7.1"}
        - {metric: pos_x, index: 0, seed: 0.03694, source: "Table 7.1", note: "not reproduced by any pose tried"}
        - {metric: pos_x, index: 1, seed: 0.03694, source: "Table 7.1"}
        - {metric: pos_x, index: 2, seed: 0.03694, source: "Table 7.1"}
        - {metric: pos_y, index: 0, seed: 0.05733, source: "Table 7.1"}
        - {metric: pos_y, index: 1, seed: 0.05759, source: "Table 7.1"}
        - {metric: pos_y, index: 2, seed: 0.05759, source: "Table 7.1"}
        - {metric: residual_x_max, note: "closed-chain constraint residual over the run (m)"}
    - label: "5 kg, NNBC 15 hidden, internal D (default)"
      figures:
        - {metric: f_ext_x, index: 1, label: "f_ext_x[1] reduction (%)", relative_to: "5 kg, without the NNBC"}
        - {metric: f_ext_y, index: 1, label: "f_ext_y[1] reduction (%)", relative_to: "5 kg, without the NNBC"}
        - {metric: pos_x, index: 1, label: "pos_x[1] reduction (%)", relative_to: "5 kg, without the NNBC"}
        - {metric: pos_y, index: 1, label: "pos_y[1] reduction (%)", relative_to: "5 kg, without the NNBC"}
        - {metric: f_int_x, index: 1, label: "f_int_x[1] reduction (%)", relative_to: "5 kg, without the NNBC", seed: 94.6, source: "Sec. 7.7 text", note: "bar: >= 85 %"}
        - {metric: f_int_x, index: 2, label: "f_int_x[2] reduction (%)", relative_to: "5 kg, without the NNBC"}
        - {metric: f_int_y, index: 1, label: "f_int_y[1] reduction (%)", relative_to: "5 kg, without the NNBC"}
        - {metric: f_int_x, index: 0, seed: 2.01236, source: "Table 7.1"}
        - {metric: f_int_x, index: 1, seed: 0.51404, source: "Table 7.1", note: "seed: -94.6 % vs without"}
        - {metric: f_int_x, index: 2, seed: 0.51248, source: "Table 7.1"}
        - {metric: f_int_y, index: 0, seed: 0.51720, source: "Table 7.1"}
        - {metric: f_int_y, index: 1, seed: 0.49638, source: "Table 7.1", note: "seed: -46.2 % vs without"}
        - {metric: f_int_y, index: 2, seed: 0.49629, source: "Table 7.1"}
        - {metric: f_ext_x, index: 0, seed: 0.81624, source: "Table 7.1"}
        - {metric: f_ext_x, index: 1, seed: 0.36121, source: "Table 7.1"}
        - {metric: f_ext_x, index: 2, seed: 0.36120, source: "Table 7.1"}
        - {metric: f_ext_y, index: 0, seed: 3.53886, source: "Table 7.1"}
        - {metric: f_ext_y, index: 1, seed: 0.01104, source: "Table 7.1"}
        - {metric: f_ext_y, index: 2, seed: 0.01105, source: "Table 7.1"}
        - {metric: pos_x, index: 0, seed: 0.03772, source: "Table 7.1"}
        - {metric: pos_x, index: 1, seed: 0.03773, source: "Table 7.1"}
        - {metric: pos_x, index: 2, seed: 0.03773, source: "Table 7.1"}
        - {metric: pos_y, index: 0, seed: 0.00692, source: "Table 7.1"}
        - {metric: pos_y, index: 1, seed: 0.00312, source: "Table 7.1"}
        - {metric: pos_y, index: 2, seed: 0.00312, source: "Table 7.1"}
    - label: "5 kg, NNBC internal D, 5 hidden nodes"
      set: {nnbc.hidden: 5}
      figures:
        - {metric: f_int_x, index: 1, label: "f_int_x[1] reduction (%)", relative_to: "5 kg, without the NNBC"}
        - {metric: f_int_x, index: 2, label: "f_int_x[2] reduction (%)", relative_to: "5 kg, without the NNBC"}
        - {metric: f_int_x, index: 1, seed: 0.51404, source: "Table 7.1"}
        - {metric: f_int_y, index: 1, seed: 0.49638, source: "Table 7.1"}
        - {metric: pos_x, index: 1, seed: 0.03773, source: "Table 7.1"}
        - {metric: pos_y, index: 1, seed: 0.00312, source: "Table 7.1"}
        - {metric: pos_y, index: 2, seed: 0.00312, source: "Table 7.1"}
    - label: "5 kg, NNBC 15 hidden, internal D, weight seed 2"
      set: {nnbc.seed: 2}
      figures:
        - {metric: f_int_x, index: 1, label: "f_int_x[1] reduction (%)", relative_to: "5 kg, without the NNBC"}
        - {metric: f_int_x, index: 2, label: "f_int_x[2] reduction (%)", relative_to: "5 kg, without the NNBC"}
        - {metric: f_int_x, index: 1, seed: 0.51404, source: "Table 7.1"}
        - {metric: f_int_y, index: 1, seed: 0.49638, source: "Table 7.1"}
        - {metric: pos_x, index: 1, seed: 0.03773, source: "Table 7.1"}
        - {metric: pos_y, index: 1, seed: 0.00312, source: "Table 7.1"}
        - {metric: pos_y, index: 2, seed: 0.00312, source: "Table 7.1"}
    - label: "5 kg, NNBC 15 hidden, internal D, no push penalty"
      set: {nnbc.push_penalty: 0.0}
      figures:
        - {metric: f_int_x, index: 1, label: "f_int_x[1] reduction (%)", relative_to: "5 kg, without the NNBC", note: "the seed's step C: the initial push stays"}
        - {metric: f_int_x, index: 2, label: "f_int_x[2] reduction (%)", relative_to: "5 kg, without the NNBC"}
        - {metric: f_int_x, index: 1, seed: 0.51404, source: "Table 7.1"}
        - {metric: f_int_y, index: 1, seed: 0.49638, source: "Table 7.1"}
        - {metric: pos_x, index: 1, seed: 0.03773, source: "Table 7.1"}
        - {metric: pos_y, index: 1, seed: 0.00312, source: "Table 7.1"}
        - {metric: pos_y, index: 2, seed: 0.00312, source: "Table 7.1"}
    - label: "5 kg, NNBC 15 hidden, internal D, no push penalty, weight seed 2"
      set: {nnbc.push_penalty: 0.0, nnbc.seed: 2}
      figures:
        - {metric: f_int_x, index: 1, label: "f_int_x[1] reduction (%)", relative_to: "5 kg, without the NNBC"}
        - {metric: f_int_x, index: 2, label: "f_int_x[2] reduction (%)", relative_to: "5 kg, without the NNBC"}
        - {metric: f_int_x, index: 1, seed: 0.51404, source: "Table 7.1"}
        - {metric: f_int_y, index: 1, seed: 0.49638, source: "Table 7.1"}
        - {metric: pos_x, index: 1, seed: 0.03773, source: "Table 7.1"}
        - {metric: pos_y, index: 1, seed: 0.00312, source: "Table 7.1"}
        - {metric: pos_y, index: 2, seed: 0.00312, source: "Table 7.1"}
    - label: "5 kg, NNBC 15 hidden, D derived at mid-stroke, no push penalty"
      set: {nnbc.direction: derived_fixed, nnbc.push_penalty: 0.0}
      figures:
        - {metric: f_int_x, index: 1, label: "f_int_x[1] reduction (%)", relative_to: "5 kg, without the NNBC", note: "the previous default"}
        - {metric: f_int_x, index: 2, label: "f_int_x[2] reduction (%)", relative_to: "5 kg, without the NNBC"}
        - {metric: f_int_x, index: 1, seed: 0.51404, source: "Table 7.1"}
        - {metric: f_int_y, index: 1, seed: 0.49638, source: "Table 7.1"}
        - {metric: pos_x, index: 1, seed: 0.03773, source: "Table 7.1"}
        - {metric: pos_y, index: 1, seed: 0.00312, source: "Table 7.1"}
        - {metric: pos_y, index: 2, seed: 0.00312, source: "Table 7.1"}
    - label: "5 kg, NNBC 15 hidden, D derived at mid-stroke"
      set: {nnbc.direction: derived_fixed}
      figures:
        - {metric: f_int_x, index: 1, label: "f_int_x[1] reduction (%)", relative_to: "5 kg, without the NNBC"}
        - {metric: f_int_x, index: 2, label: "f_int_x[2] reduction (%)", relative_to: "5 kg, without the NNBC"}
        - {metric: f_int_x, index: 1, seed: 0.51404, source: "Table 7.1"}
        - {metric: f_int_y, index: 1, seed: 0.49638, source: "Table 7.1"}
        - {metric: pos_x, index: 1, seed: 0.03773, source: "Table 7.1"}
        - {metric: pos_y, index: 1, seed: 0.00312, source: "Table 7.1"}
        - {metric: pos_y, index: 2, seed: 0.00312, source: "Table 7.1"}
    - label: "5 kg, NNBC 15 hidden, D derived at the current configuration, no push penalty"
      set: {nnbc.direction: derived_current, nnbc.push_penalty: 0.0}
      figures:
        - {metric: f_int_x, index: 1, label: "f_int_x[1] reduction (%)", relative_to: "5 kg, without the NNBC"}
        - {metric: f_int_x, index: 2, label: "f_int_x[2] reduction (%)", relative_to: "5 kg, without the NNBC"}
        - {metric: f_int_x, index: 1, seed: 0.51404, source: "Table 7.1"}
        - {metric: f_int_y, index: 1, seed: 0.49638, source: "Table 7.1"}
        - {metric: pos_x, index: 1, seed: 0.03773, source: "Table 7.1"}
        - {metric: pos_y, index: 1, seed: 0.00312, source: "Table 7.1"}
        - {metric: pos_y, index: 2, seed: 0.00312, source: "Table 7.1"}
    - label: "5 kg, NNBC 15 hidden, D = dF/dtau_c at the current configuration, no push penalty"
      set: {nnbc.direction: sensitivity, nnbc.push_penalty: 0.0}
      figures:
        - {metric: f_int_x, index: 1, label: "f_int_x[1] reduction (%)", relative_to: "5 kg, without the NNBC"}
        - {metric: f_int_x, index: 2, label: "f_int_x[2] reduction (%)", relative_to: "5 kg, without the NNBC"}
        - {metric: f_int_x, index: 1, seed: 0.51404, source: "Table 7.1"}
        - {metric: f_int_y, index: 1, seed: 0.49638, source: "Table 7.1"}
        - {metric: pos_x, index: 1, seed: 0.03773, source: "Table 7.1"}
        - {metric: pos_y, index: 1, seed: 0.00312, source: "Table 7.1"}
        - {metric: pos_y, index: 2, seed: 0.00312, source: "Table 7.1"}
    - label: "5 kg, NNBC 15 hidden, D as printed"
      set: {nnbc.direction: printed, nnbc.push_penalty: 0.0}
      figures:
        - {metric: f_int_x, index: 1, label: "f_int_x[1] reduction (%)", relative_to: "5 kg, without the NNBC", note: "printed D: training never sees the internal force"}
        - {metric: f_int_x, index: 2, label: "f_int_x[2] reduction (%)", relative_to: "5 kg, without the NNBC"}
        - {metric: f_int_x, index: 1, seed: 0.51404, source: "Table 7.1"}
        - {metric: f_int_y, index: 1, seed: 0.49638, source: "Table 7.1"}
        - {metric: pos_x, index: 1, seed: 0.03773, source: "Table 7.1"}
        - {metric: pos_y, index: 1, seed: 0.00312, source: "Table 7.1"}
        - {metric: pos_y, index: 2, seed: 0.00312, source: "Table 7.1"}
    - label: "5 kg, NNBC 15 hidden, D printed with rows 3-4 negated"
      set: {nnbc.direction: printed_rows34_negated, nnbc.push_penalty: 0.0}
      note: "the reading of the printed D closest to the seed: every Sec. 7.7 claim is also tested on it"
      figures:
        - {metric: f_int_x, index: 1, label: "f_int_x[1] reduction (%)", relative_to: "5 kg, without the NNBC", note: "it learns to carry the object"}
        - {metric: f_int_x, index: 2, label: "f_int_x[2] reduction (%)", relative_to: "5 kg, without the NNBC"}
        - {metric: f_int_y, index: 1, label: "f_int_y[1] reduction (%)", relative_to: "5 kg, without the NNBC"}
        - {metric: f_ext_x, index: 1, label: "f_ext_x[1] reduction (%)", relative_to: "5 kg, without the NNBC"}
        - {metric: f_ext_y, index: 1, label: "f_ext_y[1] reduction (%)", relative_to: "5 kg, without the NNBC"}
        - {metric: pos_x, index: 1, label: "pos_x[1] reduction (%)", relative_to: "5 kg, without the NNBC"}
        - {metric: pos_y, index: 1, label: "pos_y[1] reduction (%)", relative_to: "5 kg, without the NNBC"}
        - {metric: f_int_x, index: 1, seed: 0.51404, source: "Table 7.1"}
        - {metric: f_int_y, index: 1, seed: 0.49638, source: "Table 7.1"}
        - {metric: pos_x, index: 1, seed: 0.03773, source: "Table 7.1"}
        - {metric: pos_y, index: 1, seed: 0.00312, source: "Table 7.1"}
        - {metric: pos_y, index: 2, seed: 0.00312, source: "Table 7.1"}
    - label: "10 kg, without the NNBC"
      set: {servo/chain.mass: 10.0, forces.mass: 10.0, nnbc.mass: 10.0, nnbc.enabled: false}
      figures:
        - {metric: f_int_x, index: 0, seed: 15.96137, source: "Table 7.2"}
        - {metric: f_int_x, index: 1, seed: 16.08066, source: "Table 7.2"}
        - {metric: f_int_x, index: 2, seed: 16.07986, source: "Table 7.2"}
        - {metric: f_int_y, index: 0, seed: 1.12425, source: "Table 7.2"}
        - {metric: f_int_y, index: 1, seed: 1.10789, source: "Table 7.2"}
        - {metric: f_int_y, index: 2, seed: 1.10790, source: "Table 7.2"}
        - {metric: f_ext_x, index: 0, seed: 1.40957, source: "Table 7.2"}
        - {metric: f_ext_x, index: 1, seed: 0.67540, source: "Table 7.2"}
        - {metric: f_ext_x, index: 2, seed: 0.67540, source: "Table 7.2"}
        - {metric: f_ext_y, index: 0, seed: 6.67420, source: "Table 7.2"}
        - {metric: f_ext_y, index: 1, seed: 0.06293, source: "Table 7.2"}
        - {metric: f_ext_y, index: 2, seed: 0.06294, source: "Table 7.2"}
        - {metric: pos_x, index: 0, seed: 0.03696, source: "Table 7.2"}
        - {metric: pos_x, index: 1, seed: 0.03696, source: "Table 7.2"}
        - {metric: pos_x, index: 2, seed: 0.03696, source: "Table 7.2"}
        - {metric: pos_y, index: 0, seed: 0.11624, source: "Table 7.2"}
        - {metric: pos_y, index: 1, seed: 0.11669, source: "Table 7.2"}
        - {metric: pos_y, index: 2, seed: 0.11669, source: "Table 7.2"}
        - {metric: residual_x_max, note: "closed-chain constraint residual over the run (m)"}
    - label: "10 kg, NNBC 20 hidden, internal D (default)"
      set: {servo/chain.mass: 10.0, forces.mass: 10.0, nnbc.mass: 10.0, nnbc.hidden: 20}
      figures:
        - {metric: f_int_x, index: 1, label: "f_int_x[1] reduction (%)", relative_to: "10 kg, without the NNBC", seed: 89.8, source: "Sec. 7.7 text", note: "bar: >= 85 %; the table gives -88.2 % (window 2), -88.5 % (window 3)"}
        - {metric: f_int_x, index: 2, label: "f_int_x[2] reduction (%)", relative_to: "10 kg, without the NNBC"}
        - {metric: f_int_y, index: 1, label: "f_int_y[1] reduction (%)", relative_to: "10 kg, without the NNBC"}
        - {metric: f_int_x, index: 0, seed: 3.75179, source: "Table 7.2"}
        - {metric: f_int_x, index: 1, seed: 1.89737, source: "Table 7.2", note: "text: -89.8 %; the table gives -88.2 % (window 2), -88.5 % (window 3)"}
        - {metric: f_int_x, index: 2, seed: 1.84620, source: "Table 7.2"}
        - {metric: f_int_y, index: 0, seed: 1.11996, source: "Table 7.2"}
        - {metric: f_int_y, index: 1, seed: 1.11099, source: "Table 7.2"}
        - {metric: f_int_y, index: 2, seed: 1.10275, source: "Table 7.2"}
        - {metric: f_ext_x, index: 0, seed: 1.84460, source: "Table 7.2"}
        - {metric: f_ext_x, index: 1, seed: 0.88516, source: "Table 7.2"}
        - {metric: f_ext_x, index: 2, seed: 0.85093, source: "Table 7.2"}
        - {metric: f_ext_y, index: 0, seed: 9.57597, source: "Table 7.2"}
        - {metric: f_ext_y, index: 1, seed: 0.26797, source: "Table 7.2"}
        - {metric: f_ext_y, index: 2, seed: 0.13169, source: "Table 7.2"}
        - {metric: pos_x, index: 0, seed: 0.03903, source: "Table 7.2"}
        - {metric: pos_x, index: 1, seed: 0.03896, source: "Table 7.2"}
        - {metric: pos_x, index: 2, seed: 0.03882, source: "Table 7.2"}
        - {metric: pos_y, index: 0, seed: 0.01390, source: "Table 7.2"}
        - {metric: pos_y, index: 1, seed: 0.00657, source: "Table 7.2"}
        - {metric: pos_y, index: 2, seed: 0.00652, source: "Table 7.2"}
    - label: "10 kg, NNBC internal D, 5 hidden nodes"
      set: {servo/chain.mass: 10.0, forces.mass: 10.0, nnbc.mass: 10.0, nnbc.hidden: 5}
      figures:
        - {metric: f_int_x, index: 1, label: "f_int_x[1] reduction (%)", relative_to: "10 kg, without the NNBC"}
        - {metric: f_int_x, index: 2, label: "f_int_x[2] reduction (%)", relative_to: "10 kg, without the NNBC"}
        - {metric: f_int_x, index: 1, seed: 1.89737, source: "Table 7.2"}
        - {metric: f_int_y, index: 1, seed: 1.11099, source: "Table 7.2"}
        - {metric: pos_x, index: 1, seed: 0.03896, source: "Table 7.2"}
        - {metric: pos_y, index: 1, seed: 0.00657, source: "Table 7.2"}
        - {metric: pos_y, index: 2, seed: 0.00652, source: "Table 7.2"}
    - label: "10 kg, NNBC 20 hidden, internal D, no push penalty"
      set: {servo/chain.mass: 10.0, forces.mass: 10.0, nnbc.mass: 10.0, nnbc.hidden: 20, nnbc.push_penalty: 0.0}
      figures:
        - {metric: f_int_x, index: 1, label: "f_int_x[1] reduction (%)", relative_to: "10 kg, without the NNBC", note: "the seed's step C: the initial push stays"}
        - {metric: f_int_x, index: 2, label: "f_int_x[2] reduction (%)", relative_to: "10 kg, without the NNBC"}
        - {metric: f_int_x, index: 1, seed: 1.89737, source: "Table 7.2"}
        - {metric: f_int_y, index: 1, seed: 1.11099, source: "Table 7.2"}
        - {metric: pos_x, index: 1, seed: 0.03896, source: "Table 7.2"}
        - {metric: pos_y, index: 1, seed: 0.00657, source: "Table 7.2"}
        - {metric: pos_y, index: 2, seed: 0.00652, source: "Table 7.2"}
    - label: "10 kg, NNBC 20 hidden, internal D, no push penalty, weight seed 2"
      set: {servo/chain.mass: 10.0, forces.mass: 10.0, nnbc.mass: 10.0, nnbc.hidden: 20, nnbc.push_penalty: 0.0, nnbc.seed: 2}
      figures:
        - {metric: f_int_x, index: 1, label: "f_int_x[1] reduction (%)", relative_to: "10 kg, without the NNBC"}
        - {metric: f_int_x, index: 2, label: "f_int_x[2] reduction (%)", relative_to: "10 kg, without the NNBC"}
        - {metric: f_int_x, index: 1, seed: 1.89737, source: "Table 7.2"}
        - {metric: f_int_y, index: 1, seed: 1.11099, source: "Table 7.2"}
        - {metric: pos_x, index: 1, seed: 0.03896, source: "Table 7.2"}
        - {metric: pos_y, index: 1, seed: 0.00657, source: "Table 7.2"}
        - {metric: pos_y, index: 2, seed: 0.00652, source: "Table 7.2"}
    - label: "10 kg, NNBC 20 hidden, D derived at mid-stroke, no push penalty"
      set: {servo/chain.mass: 10.0, forces.mass: 10.0, nnbc.mass: 10.0, nnbc.hidden: 20, nnbc.direction: derived_fixed, nnbc.push_penalty: 0.0}
      figures:
        - {metric: f_int_x, index: 1, label: "f_int_x[1] reduction (%)", relative_to: "10 kg, without the NNBC", note: "the previous default"}
        - {metric: f_int_x, index: 2, label: "f_int_x[2] reduction (%)", relative_to: "10 kg, without the NNBC"}
        - {metric: f_int_x, index: 1, seed: 1.89737, source: "Table 7.2"}
        - {metric: f_int_y, index: 1, seed: 1.11099, source: "Table 7.2"}
        - {metric: pos_x, index: 1, seed: 0.03896, source: "Table 7.2"}
        - {metric: pos_y, index: 1, seed: 0.00657, source: "Table 7.2"}
        - {metric: pos_y, index: 2, seed: 0.00652, source: "Table 7.2"}
    - label: "10 kg, NNBC 20 hidden, D derived at mid-stroke"
      set: {servo/chain.mass: 10.0, forces.mass: 10.0, nnbc.mass: 10.0, nnbc.hidden: 20, nnbc.direction: derived_fixed}
      figures:
        - {metric: f_int_x, index: 1, label: "f_int_x[1] reduction (%)", relative_to: "10 kg, without the NNBC"}
        - {metric: f_int_x, index: 2, label: "f_int_x[2] reduction (%)", relative_to: "10 kg, without the NNBC"}
        - {metric: f_int_x, index: 1, seed: 1.89737, source: "Table 7.2"}
        - {metric: f_int_y, index: 1, seed: 1.11099, source: "Table 7.2"}
        - {metric: pos_x, index: 1, seed: 0.03896, source: "Table 7.2"}
        - {metric: pos_y, index: 1, seed: 0.00657, source: "Table 7.2"}
        - {metric: pos_y, index: 2, seed: 0.00652, source: "Table 7.2"}
    - label: "10 kg, NNBC 20 hidden, D derived at the current configuration, no push penalty"
      set: {servo/chain.mass: 10.0, forces.mass: 10.0, nnbc.mass: 10.0, nnbc.hidden: 20, nnbc.direction: derived_current, nnbc.push_penalty: 0.0}
      figures:
        - {metric: f_int_x, index: 1, label: "f_int_x[1] reduction (%)", relative_to: "10 kg, without the NNBC"}
        - {metric: f_int_x, index: 2, label: "f_int_x[2] reduction (%)", relative_to: "10 kg, without the NNBC"}
        - {metric: f_int_x, index: 1, seed: 1.89737, source: "Table 7.2"}
        - {metric: f_int_y, index: 1, seed: 1.11099, source: "Table 7.2"}
        - {metric: pos_x, index: 1, seed: 0.03896, source: "Table 7.2"}
        - {metric: pos_y, index: 1, seed: 0.00657, source: "Table 7.2"}
        - {metric: pos_y, index: 2, seed: 0.00652, source: "Table 7.2"}
    - label: "10 kg, NNBC 20 hidden, D as printed"
      set: {servo/chain.mass: 10.0, forces.mass: 10.0, nnbc.mass: 10.0, nnbc.hidden: 20, nnbc.direction: printed, nnbc.push_penalty: 0.0}
      figures:
        - {metric: f_int_x, index: 1, label: "f_int_x[1] reduction (%)", relative_to: "10 kg, without the NNBC", note: "printed D: training never sees the internal force"}
        - {metric: f_int_x, index: 2, label: "f_int_x[2] reduction (%)", relative_to: "10 kg, without the NNBC"}
        - {metric: f_int_x, index: 1, seed: 1.89737, source: "Table 7.2"}
        - {metric: f_int_y, index: 1, seed: 1.11099, source: "Table 7.2"}
        - {metric: pos_x, index: 1, seed: 0.03896, source: "Table 7.2"}
        - {metric: pos_y, index: 1, seed: 0.00657, source: "Table 7.2"}
        - {metric: pos_y, index: 2, seed: 0.00652, source: "Table 7.2"}
    - label: "10 kg, NNBC 20 hidden, D printed with rows 3-4 negated"
      set: {servo/chain.mass: 10.0, forces.mass: 10.0, nnbc.mass: 10.0, nnbc.hidden: 20, nnbc.direction: printed_rows34_negated, nnbc.push_penalty: 0.0}
      figures:
        - {metric: f_int_x, index: 1, label: "f_int_x[1] reduction (%)", relative_to: "10 kg, without the NNBC", note: "it learns to carry the object"}
        - {metric: f_int_x, index: 2, label: "f_int_x[2] reduction (%)", relative_to: "10 kg, without the NNBC"}
        - {metric: f_int_x, index: 1, seed: 1.89737, source: "Table 7.2"}
        - {metric: f_int_y, index: 1, seed: 1.11099, source: "Table 7.2"}
        - {metric: pos_x, index: 1, seed: 0.03896, source: "Table 7.2"}
        - {metric: pos_y, index: 1, seed: 0.00657, source: "Table 7.2"}
        - {metric: pos_y, index: 2, seed: 0.00652, source: "Table 7.2"}
  claims:
    - claim: "5 kg: with the NNBC (15 hidden nodes) the RMS internal force in X is reduced by 94.6 % (here: at least 94.6 %, samples 1001-2000)"
      source: "Sec. 7.7, Table 7.1, Figs. 7.13-7.14"
      case: "5 kg, NNBC 15 hidden, internal D (default)"
      holds_if: [["f_int_x[1] reduction (%)", ">=", 94.6]]
      note: "our choice of D (internal: the torques that act on the internal force alone) and of the push penalty; see the description"
    - claim: "10 kg: the NNBC also works well with 20 hidden nodes, the X internal force is reduced by 89.8 % (here: at least 89.8 %, samples 1001-2000)"
      source: "Sec. 7.7, Table 7.2, Figs. 7.15-7.16"
      case: "10 kg, NNBC 20 hidden, internal D (default)"
      holds_if: [["f_int_x[1] reduction (%)", ">=", 89.8]]
    - claim: "with the direction matrix D as printed in Sec. 7.7 the NNBC reduces the X internal force by 94.6 % (5 kg) and 89.8 % (10 kg)"
      expected: fails
      source: "Sec. 7.7, Tables 7.1-7.2"
      holds_if:
        - [{case: "5 kg, NNBC 15 hidden, D as printed", figure: "f_int_x[1] reduction (%)"}, ">=", 94.6]
        - [{case: "10 kg, NNBC 20 hidden, D as printed", figure: "f_int_x[1] reduction (%)"}, ">=", 89.8]
      note: "the printed D repeats rows 1-2 in rows 3-4, so only the external-force error reaches the training signal; the internal force changes only incidentally, by either sign"
    - claim: "5 kg: with the NNBC (15 hidden nodes) the RMS internal force in X is reduced by 94.6 % (here: at least 94.6 %, samples 1001-2000), with the printed D's rows 3-4 negated (a likely print slip; the reading closest to the seed)"
      source: "Sec. 7.7, Table 7.1, Figs. 7.13-7.14"
      case: "5 kg, NNBC 15 hidden, D printed with rows 3-4 negated"
      compares: ["5 kg, NNBC 15 hidden, D printed with rows 3-4 negated", "5 kg, without the NNBC"]
      holds_if: [["f_int_x[1] reduction (%)", ">=", 94.6]]
    - claim: "10 kg: the NNBC also works well with 20 hidden nodes, the X internal force is reduced by 89.8 % (here: at least 89.8 %, samples 1001-2000), with the printed D's rows 3-4 negated"
      source: "Sec. 7.7, Table 7.2, Figs. 7.15-7.16"
      case: "10 kg, NNBC 20 hidden, D printed with rows 3-4 negated"
      compares: ["10 kg, NNBC 20 hidden, D printed with rows 3-4 negated", "10 kg, without the NNBC"]
      holds_if: [["f_int_x[1] reduction (%)", ">=", 89.8]]
    - claim: "5 kg: in Y the RMS internal force is reduced by 46.2 % (here: at least 46.2 %, samples 1001-2000)"
      source: "Sec. 7.7, Table 7.1"
      case: "5 kg, NNBC 15 hidden, internal D (default)"
      holds_if: [["f_int_y[1] reduction (%)", ">=", 46.2]]
    - claim: "5 kg: the external force error and the position tracking error are kept almost the same as without the coordinator (here: at most 10 % worse, samples 1001-2000)"
      source: "Sec. 7.7, Table 7.1"
      case: "5 kg, NNBC 15 hidden, internal D (default)"
      holds_if:
        - ["f_ext_x[1] reduction (%)", ">", -10.0]
        - ["f_ext_y[1] reduction (%)", ">", -10.0]
        - ["pos_x[1] reduction (%)", ">", -10.0]
        - ["pos_y[1] reduction (%)", ">", -10.0]
      note: "the seed's own Table 7.1 has the X external-force error 5 % worse (0.344 -> 0.361 N) and the Y position error 95 % lower (0.058 -> 0.003 m)"
    - claim: "5 kg: in Y the RMS internal force is reduced by 46.2 % (here: at least 46.2 %, samples 1001-2000), with the printed D's rows 3-4 negated"
      source: "Sec. 7.7, Table 7.1"
      case: "5 kg, NNBC 15 hidden, D printed with rows 3-4 negated"
      compares: ["5 kg, NNBC 15 hidden, D printed with rows 3-4 negated", "5 kg, without the NNBC"]
      holds_if: [["f_int_y[1] reduction (%)", ">=", 46.2]]
    - claim: "5 kg: the external force error and the position tracking error are kept almost the same as without the coordinator (here: at most 10 % worse, samples 1001-2000), with the printed D's rows 3-4 negated"
      expected: fails
      source: "Sec. 7.7, Table 7.1"
      case: "5 kg, NNBC 15 hidden, D printed with rows 3-4 negated"
      compares: ["5 kg, NNBC 15 hidden, D printed with rows 3-4 negated", "5 kg, without the NNBC"]
      holds_if:
        - ["f_ext_x[1] reduction (%)", ">", -10.0]
        - ["f_ext_y[1] reduction (%)", ">", -10.0]
        - ["pos_x[1] reduction (%)", ">", -10.0]
        - ["pos_y[1] reduction (%)", ">", -10.0]
      note: "with rows 3-4 negated only the internal-force error trains the network, and it ends up carrying the object (see the description): its push moves the object and shifts the load between the arms, so the Y external-force error changes by {{f_ext_y[1] reduction (%)}} % and the X position error by {{pos_x[1] reduction (%)}} % (negative: worse), while the Y position error falls by {{pos_y[1] reduction (%)}} %, as in the seed's Table 7.1"
  plots:
    - title: "5 kg: internal force in X and the object's height without and with the NNBC"
      seed_figure: "Figs. 7.13-7.14"
      cases: ["5 kg, without the NNBC", "5 kg, NNBC 15 hidden, internal D (default)"]
      panels: ["servo.f_int[0]", "servo.p[1]"]
    - title: "10 kg: internal force in X and the object's height without and with the NNBC"
      seed_figure: "Figs. 7.15-7.16"
      cases: ["10 kg, without the NNBC", "10 kg, NNBC 20 hidden, internal D (default)"]
      panels: ["servo.f_int[0]", "servo.p[1]"]
    - title: "5 kg: internal force in X with the printed D, with rows 3-4 negated and with the internal D"
      seed_figure: "Fig. 7.14"
      cases: ["5 kg, NNBC 15 hidden, D as printed", "5 kg, NNBC 15 hidden, D printed with rows 3-4 negated", "5 kg, NNBC 15 hidden, internal D (default)"]
      panels: ["servo.f_int[0]"]
      window: [10.0, 30.0]
