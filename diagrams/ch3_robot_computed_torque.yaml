name: ch3_robot_computed_torque
description: >
  Seed Ch. 3.5: the 2-link arm of Table 3.1 under the computed-torque servo Eq. (8.11)-(8.12),
  Kp = 986.96, KD = 62.83 (zeta = 1, omega_n = 10 pi rad/s), Ts = 10 ms, once with the exact
  inertia model and once with an inexact one. Not given by the seed and chosen here: the desired
  joint trajectory q_d = [0.5 sin t, 0.3 cos t] rad (the seed's "specified in joint space"), the
  inexact model H~ = 0.6 H (the seed only says "inaccurate values of the inertia matrix"), the
  arms starting on the trajectory, and RK4 with 1 ms substeps.
simulation:
  duration: 30.0
  max_step: 0.001
blocks:
  trajectory:
    type: expression
    outputs: {q: ["0.5*sin(t)", "0.3*cos(t)"]}
    derivatives: 2
  servo_exact: {type: computed_torque, sample_time: 0.01, kp: 986.96, kd: 62.83}
  arm_exact: {type: two_link_arm, q0: [0.0, 0.3], dq0: [0.5, 0.0]}
  servo_inexact:
    type: computed_torque
    sample_time: 0.01
    kp: 986.96
    kd: 62.83
    inertia_model: scaled
    inertia_scale: 0.6
  arm_inexact: {type: two_link_arm, q0: [0.0, 0.3], dq0: [0.5, 0.0]}
connections:
  - trajectory.q -> servo_exact.qd, servo_inexact.qd
  - trajectory.q_dot -> servo_exact.dqd, servo_inexact.dqd
  - trajectory.q_ddot -> servo_exact.ddqd, servo_inexact.ddqd
  - arm_exact.q -> servo_exact.q
  - arm_exact.dq -> servo_exact.dq
  - servo_exact.tau -> arm_exact.tau
  - arm_inexact.q -> servo_inexact.q
  - arm_inexact.dq -> servo_inexact.dq
  - servo_inexact.tau -> arm_inexact.tau
log: [trajectory.q, arm_exact.q, arm_inexact.q, servo_exact.tau, servo_inexact.tau]
metrics:
  - {name: rmse_q1_exact, kind: rmse, signal: "arm_exact.q[0]", reference: "trajectory.q[0]"}
  - {name: rmse_q1_inexact, kind: rmse, signal: "arm_inexact.q[0]", reference: "trajectory.q[0]"}
  - {name: rmse_q2_exact, kind: rmse, signal: "arm_exact.q[1]", reference: "trajectory.q[1]"}
  - {name: rmse_q2_inexact, kind: rmse, signal: "arm_inexact.q[1]", reference: "trajectory.q[1]"}
