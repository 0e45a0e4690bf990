name: w2_robot
description: >
  Benchmark W2: the ch3 2-link arm (Table 3.1) under computed torque (Kp 986.96, KD 62.83) at
  Ts = 10 ms, RK4 with 1 ms substeps, q_d = [0.5 sin t, 0.3 cos t], 30 s.
simulation: {duration: 30.0, max_step: 0.001}
blocks:
  trajectory:
    type: expression
    outputs: {q: ["0.5*sin(t)", "0.3*cos(t)"]}
    derivatives: 2
  servo: {type: computed_torque, sample_time: 0.01, kp: 986.96, kd: 62.83}
  arm: {type: two_link_arm, q0: [0.0, 0.3], dq0: [0.5, 0.0]}
connections:
  - trajectory.q -> servo.qd
  - trajectory.q_dot -> servo.dqd
  - trajectory.q_ddot -> servo.ddqd
  - arm.q -> servo.q
  - arm.dq -> servo.dq
  - servo.tau -> arm.tau
log: [arm.q, servo.tau]
