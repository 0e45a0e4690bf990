name: ch3_arm_servo
description: >
  One servo level of seed Ch. 3.5: the 2-link arm of Table 3.1 under the computed-torque servo
  Eq. (8.11)-(8.12), Kp = 986.96, KD = 62.83, Ts = 10 ms, exact inertia model by default (set
  servo.inertia_model / servo.inertia_scale for the inexact one). The arm starts at rest at
  q = 0. Exposes the desired (or corrected) joint trajectory qd, dqd, ddqd and the joint
  angles q. Used by ch3_robot_kbc.yaml.
blocks:
  servo: {type: computed_torque, sample_time: 0.01, kp: 986.96, kd: 62.83}
  arm: {type: two_link_arm, q0: [0.0, 0.0], dq0: [0.0, 0.0]}
connections:
  - arm.q -> servo.q
  - arm.dq -> servo.dq
  - servo.tau -> arm.tau
inputs: {qd: [servo.qd], dqd: [servo.dqd], ddqd: [servo.ddqd]}
outputs: {q: arm.q, tau: servo.tau}
