name: ch6_cylindrical_collision
description: >
  Seed Sec. 6.3: two cylindrical robots (joints 1 and 3 of a Stanford/JPL arm, phi'' = 0.7027
  tau1, P'' = 0.1379 tau3 + 8.7555) under their own PD servos (tau1 = 37.7 e_phi + 14.7 e_phi',
  tau3 = 192.2 e_P + 74.7 e_P' - 63.5; here the discrete `pid` form, the derivative a backward
  difference of the error, Ts = 10 ms), sharing a planar workspace. Robot 1 (master) is based at
  the origin, robot 2 (slave) at (d12, 0); angles are world angles (the seed's phi01 = 0,
  phi02 = pi). Each robot has a neural predictor (6 inputs P_d, phi_d at k, k-1, k-2; 8 hidden;
  6 outputs, the 1..3-step predictions; learning on line, updating mode) and a perfect
  model-based one (closed_loop_predictor); `pick1`/`pick2` choose which one the rules read
  (indices [2, 3]: perfect 2-step, [8, 9]: neural 2-step). The rules R3-1/R3-2 (safety
  margins P_s = 0.2 m, phi_s = 0.25 rad, Sec. 6.3.4) detect a predicted collision; the
  coordinator then holds the slave's planned trajectory (time scaling, plan rate 0) until no
  collision is predicted. Not given by the seed and chosen here: d12 = 1.2 m (the seed gives
  1.3 m only for its noise run); the plans (below); link half-thickness 0.05 m for the
  geometric collision metric; NN ranges, gains (0.5) and initial weights (seed 0); process
  noise on both torques (variance 4 (N m)^2 on tau1, 100 N^2 on tau3) in the noise cases only.
  Plans (channels [phi, P], cycloidal moves): 4 s of warm-up motion near the start pose (phi
  90 deg +- 20 deg, P 0.6 -> 0.9 m) so that the predictors have seen the servos, then both robots
  sweep the shared region downwards in 5 s, robot 1 from 90 deg to -90 deg, robot 2 mirrored from
  90 deg to 270 deg, P = 0.9 m; unslowed, both point at each other at t = 6.5 s and collide.
simulation:
  duration: 33.0
  max_step: 0.005
  seed: 1
blocks:
  plan1:
    type: time_scaled_plan
    sample_time: 0.01
    initial: [1.5707963, 0.6]
    moves:
      - [1, 0.3, 0.0, 1.5]
      - [1, -0.2, 1.5, 2.5]
      - [1, 0.1, 2.5, 3.5]
      - [0, -3.1415927, 3.5, 8.5]
      - [0, 3.1415927, 8.5, 13.5]
      - [0, -3.1415927, 24.0, 29.0]
  plan2:
    type: time_scaled_plan
    sample_time: 0.01
    initial: [1.5707963, 0.6]
    moves:
      - [1, 0.3, 0.0, 1.5]
      - [1, -0.2, 1.5, 2.5]
      - [1, 0.1, 2.5, 3.5]
      - [0, 3.1415927, 13.5, 18.5]
      - [0, -3.1415927, 18.5, 23.5]
      - [0, 3.1415927, 24.0, 29.0]
  servo1: {type: pid, sample_time: 0.01, size: 2, kp: [37.7, 192.2], kd: [14.7, 74.7]}
  servo2: {type: pid, sample_time: 0.01, size: 2, kp: [37.7, 192.2], kd: [14.7, 74.7]}
  offset: {type: constant, value: [0.0, -63.5]}
  noise1: {type: white_noise, sample_time: 0.01, size: 2, variance: [0.0, 0.0]}
  noise2: {type: white_noise, sample_time: 0.01, size: 2, variance: [0.0, 0.0]}
  torque1: {type: sum, signs: "+++", size: 2}
  torque2: {type: sum, signs: "+++", size: 2}
  split1: {type: demux, sizes: 2}
  split2: {type: demux, sizes: 2}
  robot1: {type: cylindrical_robot, phi0: 1.5707963, P0: 0.6, base: [0.0, 0.0]}
  robot2: {type: cylindrical_robot, phi0: 1.5707963, P0: 0.6, base: [1.2, 0.0]}
  q1: {type: mux, sizes: 2}
  q2: {type: mux, sizes: 2}
  x1: {type: mux, sizes: 4}
  x2: {type: mux, sizes: 4}
  perfect1: &perfect
    type: closed_loop_predictor
    sample_time: 0.01
    robot: cylindrical
    kp: [37.7, 192.2]
    kd: [14.7, 74.7]
    bias: [0.0, -63.5]
    horizon: 3
    substeps: 2
  perfect2: *perfect
  nn1:
    type: nn_predictor
    sample_time: 0.01
    u_size: 2
    y_size: 2
    u_taps: [0, 1, 2]
    y_taps: []
    horizon: 3
    hidden: 8
    u_min: [-2.0, 0.4]
    u_max: [2.2, 1.1]
    y_min: [-2.0, 0.4]
    y_max: [2.2, 1.1]
    seed: 0
  nn2:
    type: nn_predictor
    sample_time: 0.01
    u_size: 2
    y_size: 2
    u_taps: [0, 1, 2]
    y_taps: []
    horizon: 3
    hidden: 8
    u_min: [0.94, 0.4]
    u_max: [5.14, 1.1]
    y_min: [0.94, 0.4]
    y_max: [5.14, 1.1]
    seed: 1
  both1: {type: mux, sizes: [6, 6]}
  both2: {type: mux, sizes: [6, 6]}
  pick1: {type: selector, indices: [8, 9], size: 12}
  pick2: {type: selector, indices: [8, 9], size: 12}
  rules:
    type: cylindrical_collision_rules
    d12: 1.2
    P_s: 0.2
    phi_s: 0.25
    rules: corrected
  coord: {type: master_slave_coordinator, sample_time: 0.01, master: 1}
  rates: {type: demux, sizes: 2}
  delays: {type: mux, sizes: 2}
  dist:
    type: collision_distance
    sample_time: 0.01
    robots: cylindrical
    base2: [1.2, 0.0]
    radius1: 0.05
    radius2: 0.05
connections:
  - rates.y1 -> plan1.rate
  - rates.y2 -> plan2.rate
  - plan1.y -> servo1.r, nn1.u, perfect1.r
  - plan2.y -> servo2.r, nn2.u, perfect2.r
  - plan1.preview -> perfect1.preview
  - plan2.preview -> perfect2.preview
  - q1.y -> servo1.y, nn1.y, dist.q1
  - q2.y -> servo2.y, nn2.y, dist.q2
  - servo1.u -> torque1.u1
  - servo2.u -> torque2.u1
  - offset.y -> torque1.u2, torque2.u2
  - noise1.y -> torque1.u3
  - noise2.y -> torque2.u3
  - torque1.y -> split1.u
  - torque2.y -> split2.u
  - split1.y1 -> robot1.tau1
  - split1.y2 -> robot1.tau3
  - split2.y1 -> robot2.tau1
  - split2.y2 -> robot2.tau3
  - robot1.phi -> q1.u1, x1.u1
  - robot1.P -> q1.u2, x1.u2
  - robot1.dphi -> x1.u3
  - robot1.dP -> x1.u4
  - robot2.phi -> q2.u1, x2.u1
  - robot2.P -> q2.u2, x2.u2
  - robot2.dphi -> x2.u3
  - robot2.dP -> x2.u4
  - x1.y -> perfect1.x
  - x2.y -> perfect2.x
  - perfect1.y_hat -> both1.u1
  - perfect2.y_hat -> both2.u1
  - nn1.y_hat -> both1.u2
  - nn2.y_hat -> both2.u2
  - both1.y -> pick1.u
  - both2.y -> pick2.u
  - pick1.y -> rules.y1
  - pick2.y -> rules.y2
  - rules.detect -> coord.detect
  - plan1.delay -> delays.u1
  - plan2.delay -> delays.u2
  - delays.y -> coord.delay
  - coord.rate -> rates.u
log: [plan1.y, plan2.y, q1.y, q2.y, robot1.pos, robot2.pos, perfect1.y_hat, perfect2.y_hat, nn1.y_hat,
      nn2.y_hat, nn1.e, nn2.e, rules.detect, rules.rule, rules.Pc, rules.phic, rules.dphi, coord.rate,
      coord.master, plan2.delay, plan1.delay, dist.distance, dist.min_distance, dist.collisions]
metrics:
  - {name: min_distance, kind: final, signal: dist.min_distance}
  - {name: samples_in_collision, kind: final, signal: dist.collisions}
  - {name: slave_delay, kind: final, signal: plan2.delay}
  - {name: master_delay, kind: final, signal: plan1.delay}
  - {name: nn2_err_2step_rms, kind: rmse, signal: "nn2.e[2]", unit: samples, windows: [[2400, 3300]]}
