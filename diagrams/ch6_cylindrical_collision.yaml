name: ch6_cylindrical_collision
description: >
  Seed Sec. 6.3: two cylindrical robots (joints 1 and 3 of a Stanford/JPL arm, phi'' = 0.7027
  tau1, P'' = 0.1379 tau3 + 8.7555) under their own PD servos (tau1 = 37.7 e_phi + 14.7 e_phi',
  tau3 = 192.2 e_P + 74.7 e_P' - 63.5; here the discrete `pid` form, the derivative a backward
  difference of the error, Ts = 10 ms), sharing a planar workspace. Robot 1 (master) is based at
  the origin, robot 2 (slave) at (d12, 0); angles are world angles (the seed's phi01 = 0,
  phi02 = pi). Each robot has a neural predictor (6 inputs phi_d, P_d at k, k-1, k-2; 8 hidden;
  6 outputs, the 1..3-step predictions; on-line learning, updating mode) and a perfect
  model-based one (closed_loop_predictor); `pick1`/`pick2` choose which one the rules read
  (indices [2, 3]: perfect 2-step, [8, 9]: neural 2-step). The rules R3-1/R3-2 (safety margins
  P_s = 0.2 m, phi_s = 0.25 rad, Sec. 6.3.4) detect a predicted collision. The seed's
  strategy (Sec. 6.3.3-6.3.4, "only the position reference input of robot 2 is modified"):
  `kbc2` (cylindrical_position_kbc) searches at every sample the retraction c of robot 2's
  position reference with the decision tree of Ch. 3/5 (c in [a0, 0] = [-1, 0] m, K = 0.5,
  epsilon 2 mm, delta 1 mm, reference kept >= P_min = 0), its candidates predicted with robot
  2's closed-loop model, the correction held over the 2 predicted samples; robot 1's 2-step
  prediction comes from `pick1`. Its rule switches (`rules`, `angular_test`, `angle_function`,
  `length_test`) are those of the rules block. The variant of Sec. 6.3.4's last paragraph
  (robot 2 delayed instead): `coord` holds the slave's planned trajectory (time scaling, plan
  rate 0) while `rules` predicts a collision (cases "hold the slave's plan"; there the printed
  and corrected rules give the same run, as the held slave stops before its predicted angle
  reaches the blind band or a region where arctan and atan2 differ).
  Not given by the seed and chosen here: d12 = 1.2 m (the seed gives 1.3 m only for its noise
  run); the plans (below); link half-thickness 0.05 m for the geometric collision metric; NN
  ranges, learning gains 1.5 (0.5 leaves 2-step errors of ~0.05 rad, larger than the 2-step
  motion) and initial weights (seeds 0, 1); process noise on both joint inputs of both robots
  (variance 4 (N m)^2 on tau1, 100 N^2 on tau3: ~6 mrad / 6 mm RMS of jitter) in the noise
  cases only. Plans (channels [phi, P], cycloidal moves): P 0.6 -> 0.9 -> 0.7 -> 0.8 m in the
  first 3.5 s; warm-up for the predictors: robot 1 sweeps 90 -> -90 -> 90 deg (3.5-13.5 s) while
  robot 2 points up, then robot 2 sweeps 90 -> 270 -> 90 deg (13.5-23.5 s) while robot 1 points
  up; then both sweep the shared region downwards in 5 s from t = 24 s, robot 1 from 90 to -90
  deg, robot 2 mirrored from 90 to 270 deg, P = 0.8 m. Unslowed, both point at each other at
  t = 26.5 s and collide.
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
    eta: 1.5
    eta1: 1.5
    eta_theta: 1.5
    eta1_theta: 1.5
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
    eta: 1.5
    eta1: 1.5
    eta_theta: 1.5
    eta1_theta: 1.5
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
  prev2: {type: selector, indices: [0, 1, 2, 3], size: 6}
  kbc2:
    type: cylindrical_position_kbc
    sample_time: 0.01
    d12: 1.2
    P_s: 0.2
    phi_s: 0.25
    rules: corrected
    horizon: 2
    a0: -1.0
    P_min: 0.0
  coord: {type: master_slave_coordinator, sample_time: 0.01, master: 1, enabled: false}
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
  - plan2.y -> kbc2.r
  - kbc2.r_mod -> servo2.r, nn2.u, perfect2.r
  - plan1.preview -> perfect1.preview
  - plan2.preview -> perfect2.preview, prev2.u
  - prev2.y -> kbc2.preview
  - pick1.y -> kbc2.y1
  - x2.y -> kbc2.x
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
log: [plan1.y, plan2.y, kbc2.r_mod, kbc2.c, kbc2.detect0, kbc2.detect, kbc2.iterations, q1.y, q2.y, robot1.pos, robot2.pos, perfect1.y_hat, perfect2.y_hat, nn1.y_hat,
      nn2.y_hat, nn1.e, nn2.e, rules.detect, rules.rule, rules.Pc, rules.phic, rules.dphi, coord.rate,
      coord.master, plan2.delay, plan1.delay, dist.distance, dist.min_distance, dist.collisions]
metrics:
  - {name: min_distance, kind: final, signal: dist.min_distance}
  - {name: samples_in_collision, kind: final, signal: dist.collisions}
  - {name: slave_delay, kind: final, signal: plan2.delay}
  - {name: master_delay, kind: final, signal: plan1.delay}
  - {name: nn2_err_2step_rms, kind: rmse, signal: "nn2.e[2]", unit: samples, windows: [[2400, 3300]]}
  - {name: final_master, kind: final, signal: coord.master}
  - {name: retraction_max, kind: max_abs, signal: kbc2.c}
  - {name: nn2_phi2_conv, kind: rmse, signal: "nn2.e[2]", unit: samples, windows: [[0, 50], [200, 250]]}
  - {name: nn2_P2_conv, kind: rmse, signal: "nn2.e[3]", unit: samples, windows: [[0, 50], [200, 250]]}
reproduce:
  experiment: "Ch. 6.3 two cylindrical robots, collision avoidance (seed Figs. 6.4-6.6)"
  cases:
    - label: "no coordinator"
      set: {kbc2.enabled: false}
      figures:
        - {metric: min_distance, note: "m, links 0.1 m thick; <= 0 is a collision"}
        - {metric: samples_in_collision}
    - label: "position reference, printed R3-1/R3-2, NN predictor (seed's set-up)"
      set: {kbc2.rules: printed, rules.rules: printed}
      figures:
        - {metric: min_distance, note: "seed: avoided (Fig. 6.5), no figure"}
        - {metric: samples_in_collision}
        - {metric: retraction_max, note: "m, largest retraction c of robot 2's position reference"}
        - {metric: master_delay, note: "s, how far robot 1's plan was held back"}
        - {metric: nn2_phi2_conv, index: 0, label: "nn2 2-step phi error, samples 0-50", note: "rad RMS"}
        - {metric: nn2_phi2_conv, index: 1, label: "nn2 2-step phi error, samples 200-250", note: "rad RMS"}
        - {metric: nn2_P2_conv, index: 0, label: "nn2 2-step P error, samples 0-50", note: "m RMS"}
        - {metric: nn2_P2_conv, index: 1, label: "nn2 2-step P error, samples 200-250", note: "m RMS"}
    - label: "position reference, printed R3-1/R3-2, perfect predictor"
      set: {kbc2.rules: printed, rules.rules: printed, pick1.indices: [2, 3], pick2.indices: [2, 3]}
      figures:
        - {metric: min_distance}
        - {metric: samples_in_collision}
        - {metric: retraction_max}
    - label: "position reference, corrected rules, NN predictor"
      figures:
        - {metric: min_distance}
        - {metric: samples_in_collision}
        - {metric: retraction_max}
        - {metric: master_delay}
        - {metric: nn2_err_2step_rms, note: "rad, robot 2's 2-step phi error over the joint sweep (seed: Fig. 6.4)"}
    - label: "position reference, corrected rules, perfect predictor"
      set: {pick1.indices: [2, 3], pick2.indices: [2, 3]}
      figures:
        - {metric: min_distance}
        - {metric: samples_in_collision}
        - {metric: retraction_max}
    - label: "position reference, printed R3-1/R3-2 but the angular test corrected (no blind band), NN predictor"
      set: {kbc2.rules: printed, rules.rules: printed, kbc2.angular_test: corrected}
      figures:
        - {metric: min_distance}
        - {metric: samples_in_collision}
        - {metric: retraction_max}
    - label: "position reference, printed R3-1/R3-2 but atan2 (angle function corrected), NN predictor"
      set: {kbc2.rules: printed, rules.rules: printed, kbc2.angle_function: corrected}
      figures:
        - {metric: min_distance}
        - {metric: samples_in_collision}
        - {metric: retraction_max}
    - label: "position reference, corrected rules but the angular test as printed, NN predictor"
      set: {kbc2.angular_test: printed}
      figures:
        - {metric: min_distance}
        - {metric: samples_in_collision}
        - {metric: retraction_max}
    - label: "position reference, printed R3-3/R3-4 (refined D of Eq. 6.4), NN predictor"
      set: {kbc2.rules: printed, rules.rules: printed, kbc2.length_test: refined}
      figures:
        - {metric: min_distance}
        - {metric: samples_in_collision}
        - {metric: retraction_max}
    - label: "position reference, corrected rules but the refined D of Eq. 6.4 (R3-3/R3-4), NN predictor"
      set: {kbc2.length_test: refined}
      figures:
        - {metric: min_distance}
        - {metric: samples_in_collision}
        - {metric: retraction_max}
    - label: "noise, d12 = 1.3 m, P_s = 0.3 m, phi_s = 0.3 rad: no coordinator"
      set: {kbc2.enabled: false, rules.d12: 1.3, kbc2.d12: 1.3, robot2.base: [1.3, 0.0], dist.base2: [1.3, 0.0], rules.P_s: 0.3, rules.phi_s: 0.3, kbc2.P_s: 0.3, kbc2.phi_s: 0.3, noise1.variance: [4.0, 100.0], noise2.variance: [4.0, 100.0]}
      figures:
        - {metric: min_distance}
        - {metric: samples_in_collision}
    - label: "noise, d12 = 1.3 m, P_s = 0.3 m, phi_s = 0.3 rad: position reference, printed rules, NN predictor"
      set: {kbc2.rules: printed, rules.rules: printed, rules.d12: 1.3, kbc2.d12: 1.3, robot2.base: [1.3, 0.0], dist.base2: [1.3, 0.0], rules.P_s: 0.3, rules.phi_s: 0.3, kbc2.P_s: 0.3, kbc2.phi_s: 0.3, noise1.variance: [4.0, 100.0], noise2.variance: [4.0, 100.0]}
      figures:
        - {metric: min_distance, note: "seed: avoided (Fig. 6.6), no figure"}
        - {metric: samples_in_collision}
        - {metric: retraction_max}
    - label: "noise, d12 = 1.3 m, P_s = 0.3 m, phi_s = 0.3 rad: position reference, corrected rules, NN predictor"
      set: {rules.d12: 1.3, kbc2.d12: 1.3, robot2.base: [1.3, 0.0], dist.base2: [1.3, 0.0], rules.P_s: 0.3, rules.phi_s: 0.3, kbc2.P_s: 0.3, kbc2.phi_s: 0.3, noise1.variance: [4.0, 100.0], noise2.variance: [4.0, 100.0]}
      figures:
        - {metric: min_distance}
        - {metric: samples_in_collision}
        - {metric: retraction_max}
    - label: "hold the slave's plan (variant), printed R3-1/R3-2, NN predictor"
      set: {kbc2.enabled: false, coord.enabled: true, kbc2.rules: printed, rules.rules: printed}
      figures:
        - {metric: min_distance}
        - {metric: samples_in_collision}
        - {metric: slave_delay}
        - {metric: master_delay, note: "s"}
    - label: "hold the slave's plan (variant), corrected rules, NN predictor"
      set: {kbc2.enabled: false, coord.enabled: true}
      figures:
        - {metric: min_distance}
        - {metric: samples_in_collision}
        - {metric: slave_delay}
    - label: "hold the slave's plan (variant), printed R3-3/R3-4 (refined D), NN predictor"
      set: {kbc2.enabled: false, coord.enabled: true, kbc2.rules: printed, rules.rules: printed, rules.length_test: refined}
      figures:
        - {metric: min_distance}
        - {metric: samples_in_collision}
        - {metric: slave_delay}
    - label: "hold the slave's plan (variant), noise, d12 = 1.3 m, P_s = 0.3 m, phi_s = 0.3 rad: printed rules, NN predictor"
      set: {kbc2.enabled: false, coord.enabled: true, kbc2.rules: printed, rules.rules: printed, rules.d12: 1.3, kbc2.d12: 1.3, robot2.base: [1.3, 0.0], dist.base2: [1.3, 0.0], rules.P_s: 0.3, rules.phi_s: 0.3, kbc2.P_s: 0.3, kbc2.phi_s: 0.3, noise1.variance: [4.0, 100.0], noise2.variance: [4.0, 100.0]}
      figures:
        - {metric: min_distance}
        - {metric: samples_in_collision}
        - {metric: slave_delay}
    - label: "hold the slave's plan (variant), corrected rules, slave's max_delay 0.5 s (role switch rule)"
      set: {kbc2.enabled: false, coord.enabled: true, coord.max_delay: 0.5}
      figures:
        - {metric: min_distance}
        - {metric: samples_in_collision}
        - {metric: slave_delay}
        - {metric: master_delay}
        - {metric: final_master, note: "robot that is master at the end (1 or 2)"}
  claims:
    - claim: "under the KBC's coordination (rules R3-1/R3-2 as printed, NN predictor, robot 2's position reference modified) the robots do not collide, where without it they would"
      expected: fails
      source: "Sec. 6.3.3-6.3.4, Fig. 6.5"
      case: "position reference, printed R3-1/R3-2, NN predictor (seed's set-up)"
      holds_if:
        - [{case: "no coordinator", figure: min_distance}, "<=", 0.0]
        - [min_distance, ">", 0.0]
      note: "the single erratum that makes it fail is the printed angular test (Eq. 6.3 with the sign conditions of R3-1/R3-2): robot 2 keeps sweeping while it retracts, its predicted angle crosses the blind band -phi_s < dphi < 0, the retraction is released there (retraction_max hits the P_min bound late) and the links meet; with only the angular test corrected the claim holds, with only atan2 it still fails (the two single-switch cases)"
    - claim: "the NN-based predictor converges within 250 sampling intervals (here: robot 2's RMS 2-step errors over samples 200-250 are below those over samples 0-50 and below 0.01 rad and 0.01 m)"
      source: "Sec. 6.3.4, Fig. 6.4"
      case: "position reference, printed R3-1/R3-2, NN predictor (seed's set-up)"
      compares: ["position reference, printed R3-1/R3-2, NN predictor (seed's set-up)"]
      holds_if:
        - ["nn2 2-step phi error, samples 200-250", "<", "nn2 2-step phi error, samples 0-50"]
        - ["nn2 2-step P error, samples 200-250", "<", "nn2 2-step P error, samples 0-50"]
        - ["nn2 2-step phi error, samples 200-250", "<", 0.01]
        - ["nn2 2-step P error, samples 200-250", "<", 0.01]
    - claim: "the same with the corrected rules (atan2, wrapped elevations, one angular interval)"
      source: "Sec. 6.3.4, Fig. 6.5; corrected reading"
      case: "position reference, corrected rules, NN predictor"
      holds_if:
        - [{case: "no coordinator", figure: min_distance}, "<=", 0.0]
        - [min_distance, ">", 0.0]
    - claim: "the same with R3-1/R3-2 as printed except the angular test (the blind band closed)"
      source: "Sec. 6.3.2; one erratum corrected"
      case: "position reference, printed R3-1/R3-2 but the angular test corrected (no blind band), NN predictor"
      holds_if:
        - [{case: "no coordinator", figure: min_distance}, "<=", 0.0]
        - [min_distance, ">", 0.0]
    - claim: "the same with R3-1/R3-2 as printed except atan2 for the arctan of Eq. 6.2"
      expected: fails
      source: "Sec. 6.3.1; one erratum corrected"
      case: "position reference, printed R3-1/R3-2 but atan2 (angle function corrected), NN predictor"
      holds_if:
        - [{case: "no coordinator", figure: min_distance}, "<=", 0.0]
        - [min_distance, ">", 0.0]
      note: "the angle function is not what makes the printed rules fail here: robot 1's end never passes beyond base 2, where arctan and atan2 differ"
    - claim: "the same with the corrected rules except the angular test as printed"
      expected: fails
      source: "Sec. 6.3.2; one erratum as printed"
      case: "position reference, corrected rules but the angular test as printed, NN predictor"
      holds_if:
        - [{case: "no coordinator", figure: min_distance}, "<=", 0.0]
        - [min_distance, ">", 0.0]
      note: "the printed angular test alone brings the collision back into the corrected rules"
    - claim: "robot 1 follows its own planned trajectory while robot 2 moves cautiously (its position reference is retracted) to avoid the collision (corrected rules)"
      source: "Sec. 6.3.4, Fig. 6.5"
      case: "position reference, corrected rules, NN predictor"
      holds_if:
        - [master_delay, "<", 0.01]
        - [retraction_max, ">", 0.0]
        - [min_distance, ">", 0.0]
    - claim: "R3-3/R3-4 (the refined D of Eq. 6.4) detect the collision too: P_c - P_s <= P2^ < D 'may hold without causing any collision'"
      expected: fails
      source: "Sec. 6.3.2, Eq. 6.4"
      case: "position reference, printed R3-3/R3-4 (refined D of Eq. 6.4), NN predictor"
      holds_if:
        - [min_distance, ">", 0.0]
        - [{case: "position reference, corrected rules but the refined D of Eq. 6.4 (R3-3/R3-4), NN predictor", figure: min_distance}, ">", 0.0]
      note: "the refined length test is the erratum (it is derived for phi_c >= 0 only): with every other erratum corrected and only the refined D kept, the robots still collide (second comparison)"
    - claim: "with process noise, d12 = 1.3 m, P_s = 0.3 m, phi_s = 0.3 rad the KBC (rules as printed) still avoids the collision"
      expected: fails
      source: "Sec. 6.3.4, Fig. 6.6"
      case: "noise, d12 = 1.3 m, P_s = 0.3 m, phi_s = 0.3 rad: position reference, printed rules, NN predictor"
      holds_if:
        - [{case: "noise, d12 = 1.3 m, P_s = 0.3 m, phi_s = 0.3 rad: no coordinator", figure: min_distance}, "<=", 0.0]
        - [min_distance, ">", 0.0]
      note: "the same blind band of the printed angular test as without noise (the corrected rules avoid it: next claim)"
    - claim: "the same with process noise and the corrected rules"
      source: "Sec. 6.3.4, Fig. 6.6; corrected reading"
      case: "noise, d12 = 1.3 m, P_s = 0.3 m, phi_s = 0.3 rad: position reference, corrected rules, NN predictor"
      holds_if:
        - [{case: "noise, d12 = 1.3 m, P_s = 0.3 m, phi_s = 0.3 rad: no coordinator", figure: min_distance}, "<=", 0.0]
        - [min_distance, ">", 0.0]
    - claim: "(variant: the slave's plan held instead of its position retracted) the printed R3-1/R3-2 avoid the collision"
      source: "Sec. 6.3.4 ('the angular reference input of robot 2 can be modified ... robot 2 will be delayed')"
      case: "hold the slave's plan (variant), printed R3-1/R3-2, NN predictor"
      holds_if:
        - [{case: "no coordinator", figure: min_distance}, "<=", 0.0]
        - [min_distance, ">", 0.0]
        - [master_delay, "<", 0.01]
        - [slave_delay, ">", 0.0]
    - claim: "(variant: the slave's plan held) printed and corrected rules give the same run: the held slave never enters the blind band"
      source: "Sec. 6.3.4; our variant"
      case: "hold the slave's plan (variant), printed R3-1/R3-2, NN predictor"
      holds_if:
        - [min_distance, ">=", {case: "hold the slave's plan (variant), corrected rules, NN predictor", figure: min_distance}]
        - [min_distance, "<=", {case: "hold the slave's plan (variant), corrected rules, NN predictor", figure: min_distance}]
        - [slave_delay, ">=", {case: "hold the slave's plan (variant), corrected rules, NN predictor", figure: slave_delay}]
        - [slave_delay, "<=", {case: "hold the slave's plan (variant), corrected rules, NN predictor", figure: slave_delay}]
    - claim: "(variant: the slave's plan held) with process noise, d12 = 1.3 m, P_s = 0.3 m, phi_s = 0.3 rad the printed rules avoid the collision"
      source: "Sec. 6.3.4, Fig. 6.6"
      case: "hold the slave's plan (variant), noise, d12 = 1.3 m, P_s = 0.3 m, phi_s = 0.3 rad: printed rules, NN predictor"
      holds_if:
        - [{case: "noise, d12 = 1.3 m, P_s = 0.3 m, phi_s = 0.3 rad: no coordinator", figure: min_distance}, "<=", 0.0]
        - [min_distance, ">", 0.0]
  plots:
    - title: "robot 2's 2-step prediction errors of the NN predictor (phi, P)"
      seed_figure: "Fig. 6.4"
      cases: ["position reference, corrected rules, NN predictor"]
      panels: ["nn2.e[2]", "nn2.e[3]"]
    - title: "the joint sweep: robot 2's position reference retracted by the KBC (printed and corrected rules) and without the KBC"
      seed_figure: "Fig. 6.5"
      cases: ["no coordinator", "position reference, printed R3-1/R3-2, NN predictor (seed's set-up)", "position reference, corrected rules, NN predictor"]
      panels: [["q1.y[0]", "q2.y[0]"], "q2.y[1]", "kbc2.c", "dist.distance"]
      window: [23.5, 31.0]
    - title: "the single erratum: the printed angular test's blind band ends the retraction; printed rules, and printed with only the angular test corrected"
      seed_figure: "Fig. 6.2"
      cases: ["position reference, printed R3-1/R3-2, NN predictor (seed's set-up)", "position reference, printed R3-1/R3-2 but the angular test corrected (no blind band), NN predictor"]
      panels: ["kbc2.detect0", "kbc2.c", "q2.y[1]", "dist.distance"]
      window: [24.0, 30.0]
    - title: "the joint sweep with process noise, d12 = 1.3 m, P_s = 0.3 m, phi_s = 0.3 rad"
      seed_figure: "Fig. 6.6"
      cases: ["noise, d12 = 1.3 m, P_s = 0.3 m, phi_s = 0.3 rad: no coordinator", "noise, d12 = 1.3 m, P_s = 0.3 m, phi_s = 0.3 rad: position reference, printed rules, NN predictor", "noise, d12 = 1.3 m, P_s = 0.3 m, phi_s = 0.3 rad: position reference, corrected rules, NN predictor"]
      panels: [["q1.y[0]", "q2.y[0]"], "q2.y[1]", "dist.distance"]
      window: [23.5, 31.0]
    - title: "variant: the slave's plan held (time scaling) instead of its position retracted, printed and corrected rules"
      cases: ["hold the slave's plan (variant), printed R3-1/R3-2, NN predictor", "hold the slave's plan (variant), corrected rules, NN predictor"]
      panels: [["q1.y[0]", "q2.y[0]"], "dist.distance", "plan2.delay"]
      window: [23.5, 31.0]
