name: ch3_robot_kbc
description: >
  Seed Ch. 3.5, second example: the 2-link arm of Table 3.1 under the computed-torque servo
  (Kp = 986.96, KD = 62.83, Ts = 10 ms), with the exact inertia matrix H and with an inexact
  one H~, each without the knowledge-based controller, with the KBC of Ch. 3.2-3.4 predicting
  candidates by Eq. 3.14 (the seed's method), and with the KBC predicting candidates from the
  self-tuning predictors' sensitivities (affine; not in the seed, for comparison): six arms on
  the same desired trajectory. The KBC corrects the joint position reference per joint,
  q_d' = q_d + c, fed by one self-tuning predictor per joint (parts/ch3_joint_kbc_*.yaml);
  the desired velocity and acceleration are passed to the servo uncorrected.
  Not given by the seed and chosen here: the desired trajectory, a square wave in joint space
  (joint 1 between 0.5 and 1.5 rad, joint 2 between 1.2 and 0.4 rad, switching together every
  1 s, so q_d' = q_d'' = 0; the seed's Sec. 3.3 discusses step trajectories). With a smooth
  trajectory that the arm starts on (ch3_robot_computed_torque.yaml), computed torque tracks
  to 1e-5 rad (exact H) or 1e-4 rad (H~) and there is nothing for the KBC to correct; steps
  make the servo error of the seed's order (0.1-0.3 rad RMS).
  Also chosen: 10 s of motion, the arm starting at rest at q = 0 (off the path: the transient
  excites the self-tuning predictors before the KBC starts at 0.5 s), H~ = 0.6 H (the seed
  says only "inaccurate values of the inertia matrix"; with exact C and G this makes the loop
  q'' = 0.6 u, slower and less damped), RK4 with 1 ms substeps, the prediction horizon d = 3
  samples (for both KBCs; set traj.parameters.d together with <coordinator>/stp1.d and
  <coordinator>/stp2.d of kbc_exact, kbc_inexact, kbca_exact and kbca_inexact; the references
  after k are taken as held at q_d(k), future_reference: hold, since Eq. 3.12 leaves
  y_r(k+1..k+d-d0) open), and the KBC search of the parts files. The figures are the RMS tracking error of joint 1 over the whole
  run, as in the seed (joint 2 is also measured). Eq. 3.14 assumes that the output follows a
  reference change with unit gain at once; for a 10 ms servo with omega_n = 10 pi rad/s the
  d-step response to a reference step is far below one, so the Eq. 3.14 KBC corrects too
  little; the affine KBC knows the estimated gain.
simulation:
  duration: 10.0
  max_step: 0.001
  jit: "off"           # a short run: the CasADi VM is faster than compiling C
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
  # exact H
  arm_exact: {type: diagram, file: parts/ch3_arm_servo.yaml}
  arm_exact_kbc: {type: diagram, file: parts/ch3_arm_servo.yaml}
  kbc_exact: {type: diagram, file: parts/ch3_joint_kbc_ratio.yaml}
  arm_exact_kbca: {type: diagram, file: parts/ch3_arm_servo.yaml}
  kbca_exact: {type: diagram, file: parts/ch3_joint_kbc_affine.yaml}
  # inexact H~ = 0.6 H
  arm_inexact:
    type: diagram
    file: parts/ch3_arm_servo.yaml
    set: {servo.inertia_model: scaled, servo.inertia_scale: 0.6}
  arm_inexact_kbc:
    type: diagram
    file: parts/ch3_arm_servo.yaml
    set: {servo.inertia_model: scaled, servo.inertia_scale: 0.6}
  kbc_inexact: {type: diagram, file: parts/ch3_joint_kbc_ratio.yaml}
  arm_inexact_kbca:
    type: diagram
    file: parts/ch3_arm_servo.yaml
    set: {servo.inertia_model: scaled, servo.inertia_scale: 0.6}
  kbca_inexact: {type: diagram, file: parts/ch3_joint_kbc_affine.yaml}
connections:
  - traj.qd -> arm_exact.qd, arm_inexact.qd, kbc_exact.qd, kbc_inexact.qd, kbca_exact.qd, kbca_inexact.qd
  - traj.qd_ahead -> kbc_exact.qd_ahead, kbc_inexact.qd_ahead, kbca_exact.qd_ahead, kbca_inexact.qd_ahead
  - zero.y -> arm_exact.dqd, arm_exact.ddqd, arm_inexact.dqd, arm_inexact.ddqd
  - zero.y -> arm_exact_kbc.dqd, arm_exact_kbc.ddqd, arm_inexact_kbc.dqd, arm_inexact_kbc.ddqd
  - zero.y -> arm_exact_kbca.dqd, arm_exact_kbca.ddqd, arm_inexact_kbca.dqd, arm_inexact_kbca.ddqd
  - kbc_exact.qr -> arm_exact_kbc.qd
  - arm_exact_kbc.q -> kbc_exact.q
  - kbca_exact.qr -> arm_exact_kbca.qd
  - arm_exact_kbca.q -> kbca_exact.q
  - kbc_inexact.qr -> arm_inexact_kbc.qd
  - arm_inexact_kbc.q -> kbc_inexact.q
  - kbca_inexact.qr -> arm_inexact_kbca.qd
  - arm_inexact_kbca.q -> kbca_inexact.q
log: [traj.qd, arm_exact.q, arm_exact_kbc.q, arm_exact_kbca.q, arm_inexact.q, arm_inexact_kbc.q,
      arm_inexact_kbca.q, kbc_exact.c, kbca_exact.c, kbc_inexact.c, kbca_inexact.c,
      kbc_exact.status, kbca_exact.status]
metrics:
  - {name: rmse_q1_exact, kind: rmse, signal: "arm_exact.q[0]", reference: "traj.qd[0]"}
  - {name: rmse_q1_exact_kbc, kind: rmse, signal: "arm_exact_kbc.q[0]", reference: "traj.qd[0]"}
  - {name: rmse_q1_exact_kbca, kind: rmse, signal: "arm_exact_kbca.q[0]", reference: "traj.qd[0]"}
  - {name: rmse_q1_inexact, kind: rmse, signal: "arm_inexact.q[0]", reference: "traj.qd[0]"}
  - {name: rmse_q1_inexact_kbc, kind: rmse, signal: "arm_inexact_kbc.q[0]", reference: "traj.qd[0]"}
  - {name: rmse_q1_inexact_kbca, kind: rmse, signal: "arm_inexact_kbca.q[0]", reference: "traj.qd[0]"}
  - {name: rmse_q2_exact, kind: rmse, signal: "arm_exact.q[1]", reference: "traj.qd[1]"}
  - {name: rmse_q2_exact_kbc, kind: rmse, signal: "arm_exact_kbc.q[1]", reference: "traj.qd[1]"}
  - {name: rmse_q2_exact_kbca, kind: rmse, signal: "arm_exact_kbca.q[1]", reference: "traj.qd[1]"}
  - {name: rmse_q2_inexact, kind: rmse, signal: "arm_inexact.q[1]", reference: "traj.qd[1]"}
  - {name: rmse_q2_inexact_kbc, kind: rmse, signal: "arm_inexact_kbc.q[1]", reference: "traj.qd[1]"}
  - {name: rmse_q2_inexact_kbca, kind: rmse, signal: "arm_inexact_kbca.q[1]", reference: "traj.qd[1]"}
reproduce:
  experiment: "Ch. 3.5 2-link arm, computed torque, KBC (seed Figs. 3.7-3.10)"
  cases:
    - label: "d = 3 (default)"
      figures:
        - {metric: rmse_q1_inexact, seed: 0.29228, source: "Sec. 3.5 text (Fig. 3.7)",
           note: "trajectory and H~ not given: ours are steps and 0.6 H"}
        - {metric: rmse_q1_inexact_kbc, seed: 0.09654, source: "Sec. 3.5 text (Fig. 3.8)", note: "Eq. 3.14 candidates"}
        - {metric: rmse_q1_inexact_kbca, note: "affine candidates (not in the seed)"}
        - {metric: rmse_q1_exact, seed: 0.23962, source: "Sec. 3.5 text (Fig. 3.9)"}
        - {metric: rmse_q1_exact_kbc, seed: 0.04230, source: "Sec. 3.5 text (Fig. 3.10)", note: "Eq. 3.14 candidates"}
        - {metric: rmse_q1_exact_kbca, note: "affine candidates (not in the seed)"}
    - label: "d = 1"
      set: {traj.parameters: {d: 1},
            kbc_exact/stp1.d: 1, kbc_exact/stp2.d: 1, kbc_inexact/stp1.d: 1, kbc_inexact/stp2.d: 1,
            kbca_exact/stp1.d: 1, kbca_exact/stp2.d: 1, kbca_inexact/stp1.d: 1, kbca_inexact/stp2.d: 1}
      figures:
        - {metric: rmse_q1_inexact_kbc, seed: 0.09654, source: "Sec. 3.5 text (Fig. 3.8)"}
        - {metric: rmse_q1_inexact_kbca}
        - {metric: rmse_q1_exact_kbc, seed: 0.04230, source: "Sec. 3.5 text (Fig. 3.10)"}
        - {metric: rmse_q1_exact_kbca}
    - label: "d = 5"
      set: {traj.parameters: {d: 5},
            kbc_exact/stp1.d: 5, kbc_exact/stp2.d: 5, kbc_inexact/stp1.d: 5, kbc_inexact/stp2.d: 5,
            kbca_exact/stp1.d: 5, kbca_exact/stp2.d: 5, kbca_inexact/stp1.d: 5, kbca_inexact/stp2.d: 5}
      figures:
        - {metric: rmse_q1_inexact_kbc, seed: 0.09654, source: "Sec. 3.5 text (Fig. 3.8)"}
        - {metric: rmse_q1_inexact_kbca}
        - {metric: rmse_q1_exact_kbc, seed: 0.04230, source: "Sec. 3.5 text (Fig. 3.10)"}
        - {metric: rmse_q1_exact_kbca}
  claims:
    - claim: "the KBC lowers the RMS tracking error of joint 1 with an inexact inertia matrix"
      source: "Sec. 3.5, Figs. 3.7-3.8"
      case: "d = 3 (default)"
      compares: ["d = 3 (default)"]
      holds_if: [[rmse_q1_inexact_kbc, "<", rmse_q1_inexact]]
    - claim: "the KBC lowers the RMS tracking error of joint 1 with the exact inertia matrix"
      source: "Sec. 3.5, Figs. 3.9-3.10"
      case: "d = 3 (default)"
      compares: ["d = 3 (default)"]
      holds_if: [[rmse_q1_exact_kbc, "<", rmse_q1_exact]]
    - claim: "the KBC lowers the RMS tracking error of joint 1, exact and inexact inertia, horizons d = 1 and 5"
      source: "Sec. 3.5, Figs. 3.7-3.10"
      holds_if:
        - [{case: "d = 1", figure: rmse_q1_inexact_kbc}, "<", {case: "d = 3 (default)", figure: rmse_q1_inexact}]
        - [{case: "d = 1", figure: rmse_q1_exact_kbc}, "<", {case: "d = 3 (default)", figure: rmse_q1_exact}]
        - [{case: "d = 5", figure: rmse_q1_inexact_kbc}, "<", {case: "d = 3 (default)", figure: rmse_q1_inexact}]
        - [{case: "d = 5", figure: rmse_q1_exact_kbc}, "<", {case: "d = 3 (default)", figure: rmse_q1_exact}]
  plots:
    - title: "Joint 1 with the inexact inertia matrix, without and with the KBC (d = 3)"
      seed_figure: "Figs. 3.7-3.8"
      panels: [["traj.qd[0]", "arm_inexact.q[0]", "arm_inexact_kbc.q[0]"], ["kbc_inexact.c"]]
      window: [0, 4]
    - title: "Joint 1 with the exact inertia matrix, without and with the KBC (d = 3)"
      seed_figure: "Figs. 3.9-3.10"
      panels: [["traj.qd[0]", "arm_exact.q[0]", "arm_exact_kbc.q[0]"], ["kbc_exact.c"]]
      window: [0, 4]
