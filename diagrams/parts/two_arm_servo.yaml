name: two_arm_servo
description: >
  Servo level of two 2-link arms (Table 3.1) rigidly holding a point object (seed Ch. 5.5,
  Ch. 7.6, Appendix A): the object's desired trajectory is turned into each arm's desired joint
  trajectory by inverse kinematics and Jacobians (object_trajectory_ik, elbow branches -1 / +1
  for the joint ranges of Sec. 7.7), each arm has its own computed-torque servo (Eq. 5.6 / 7.25)
  at Ts = 10 ms with the exact single-arm model (it knows nothing of the object or of the other
  arm), tau_i = tau_ip + tau_ic (Sec. 7.6), and the closed chain two_arm_object is the plant.
  Chosen here (the seed gives none of them): the servo gains of Table 8.1 group 1
  (Kp 157.90, KD 18.85), bases 2 m apart, the object starting at (0.5, 1.0) m at rest, RK4 with
  the engine's max_step (set 1 ms in the top diagram). The Ch. 5 KBC corrects only the desired
  accelerations, so each end-effector's desired acceleration is its own input (a1_d, a2_d);
  the Ch. 7 NNBC adds torques (tau_c1, tau_c2). Wire zeros into tau_c1/tau_c2 and the object's
  desired acceleration into a1_d and a2_d for the uncoordinated servo level. The object's mass
  is chain.mass (set it together with the coordinator's).
blocks:
  ik: {type: object_trajectory_ik, sample_time: 0.01, base_distance: 2.0, elbow1: -1, elbow2: 1,
       acceleration_inputs: per_arm}
  servo1: {type: computed_torque, sample_time: 0.01, kp: 157.90, kd: 18.85}
  servo2: {type: computed_torque, sample_time: 0.01, kp: 157.90, kd: 18.85}
  tau1: {type: sum, signs: "++", size: 2, sample_time: 0.01}
  tau2: {type: sum, signs: "++", size: 2, sample_time: 0.01}
  chain: {type: two_arm_object, base_distance: 2.0, mass: 5.0, p0: [0.5, 1.0], elbow1: -1, elbow2: 1}
connections:
  - ik.qd1 -> servo1.qd
  - ik.dqd1 -> servo1.dqd
  - ik.ddqd1 -> servo1.ddqd
  - ik.qd2 -> servo2.qd
  - ik.dqd2 -> servo2.dqd
  - ik.ddqd2 -> servo2.ddqd
  - chain.q1 -> servo1.q
  - chain.dq1 -> servo1.dq
  - chain.q2 -> servo2.q
  - chain.dq2 -> servo2.dq
  - servo1.tau -> tau1.u1
  - servo2.tau -> tau2.u1
  - tau1.y -> chain.tau1
  - tau2.y -> chain.tau2
inputs:
  p_d: [ik.p]
  v_d: [ik.v]
  a1_d: [ik.a1]
  a2_d: [ik.a2]
  tau_c1: [tau1.u2]
  tau_c2: [tau2.u2]
outputs:
  p: chain.p
  v: chain.v
  a: chain.a
  q1: chain.q1
  q2: chain.q2
  dq1: chain.dq1
  dq2: chain.dq2
  f1: chain.f1
  f2: chain.f2
  f_int: chain.f_int
  f_ext: chain.f_ext
  residual: chain.residual
  residual_v: chain.residual_v
  tau1: tau1.y
  tau2: tau2.y
  tau_p1: servo1.tau
  tau_p2: servo2.tau
  qd1: ik.qd1
  qd2: ik.qd2
