name: ch6_revolute_collision
description: >
  Seed Sec. 6.4: two revolute 2-link robots (Table 3.1) in a shared planar workspace, robot 1
  (master) based at the origin, robot 2 (slave) at (d12, 0) = (2, 0); angles are world angles
  (phi02 = pi). The X-Y plane is horizontal (Sec. 6.2: the robots' Z motion is free), so the
  arms run with g = 0. Each robot has its own PD servo (Sec. 6.4.4 gives none: kp = [1500, 250],
  kd = [300, 40], the discrete `pid` form, Ts = 10 ms, chosen here), a neural predictor (6 inputs
  q_i1d, q_i2d at k, k-1, k-2; 8 hidden; 6 outputs, the 1..3-step predictions; on-line learning
  gains 1.5, initial weights seeds 0/1) and a perfect model-based one; `pick1`/`pick2` choose
  the 2-step prediction the rules read (indices [2, 3] perfect, [8, 9] neural). The rules are
  the simplified R4-7/R4-8 of Sec. 6.4.4 (P_s = 0.05 m, phi_s = 0.2 rad); a predicted collision
  holds robot 2's planned trajectory (time scaling, plan rate 0). Planned trajectories: Table
  6.1 with cycloidal moves and t_f = 5 s (q11: 90 -> -90 deg, q12: 0 -> 90 -> 0 deg with zero
  rate and acceleration at t_f/2, robot 2 mirrored: q21: 90 -> 270 deg, q22: 0 -> -90 -> 0 deg;
  the table's "max" acceleration at the middle of q11 is read as the middle of the move).
  Chosen here: before the joint motion each robot runs its Table 6.1 motion forwards and back
  alone while the other points straight up (20 s of warm-up for the predictors); then both start
  the Table 6.1 motion at t = 21 s and, unslowed, meet with both arms on (1, 0)-(1, 1) at
  t = 23.5 s. Link half-thickness 0.05 m for the geometric metric; process noise (noise cases
  only) on both joint torques of both arms, variances 400 and 25 (N m)^2 (~2 and 4 mrad RMS of
  jitter). PD tracking error ~0.01 / 0.02 rad RMS (q1 / q2) in the warm-up.
simulation:
  duration: 30.0
  max_step: 0.005
  seed: 1
blocks:
  plan1:
    type: time_scaled_plan
    sample_time: 0.01
    initial: [1.5707963, 0.0]
    moves:
      - [0, -3.1415927, 0.0, 5.0]
      - [1, 1.5707963, 0.0, 2.5]
      - [1, -1.5707963, 2.5, 5.0]
      - [0, 3.1415927, 5.0, 10.0]
      - [1, 1.5707963, 5.0, 7.5]
      - [1, -1.5707963, 7.5, 10.0]
      - [0, -3.1415927, 21.0, 26.0]
      - [1, 1.5707963, 21.0, 23.5]
      - [1, -1.5707963, 23.5, 26.0]
  plan2:
    type: time_scaled_plan
    sample_time: 0.01
    initial: [1.5707963, 0.0]
    moves:
      - [0, 3.1415927, 10.0, 15.0]
      - [1, -1.5707963, 10.0, 12.5]
      - [1, 1.5707963, 12.5, 15.0]
      - [0, -3.1415927, 15.0, 20.0]
      - [1, -1.5707963, 15.0, 17.5]
      - [1, 1.5707963, 17.5, 20.0]
      - [0, 3.1415927, 21.0, 26.0]
      - [1, -1.5707963, 21.0, 23.5]
      - [1, 1.5707963, 23.5, 26.0]
  servo1: {type: pid, sample_time: 0.01, size: 2, kp: [1500.0, 250.0], kd: [300.0, 40.0]}
  servo2: {type: pid, sample_time: 0.01, size: 2, kp: [1500.0, 250.0], kd: [300.0, 40.0]}
  noise1: {type: white_noise, sample_time: 0.01, size: 2, variance: [0.0, 0.0]}
  noise2: {type: white_noise, sample_time: 0.01, size: 2, variance: [0.0, 0.0]}
  torque1: {type: sum, signs: "++", size: 2}
  torque2: {type: sum, signs: "++", size: 2}
  robot1: {type: two_link_arm, g: 0.0, q0: [1.5707963, 0.0]}
  robot2: {type: two_link_arm, g: 0.0, q0: [1.5707963, 0.0]}
  x1: {type: mux, sizes: [2, 2]}
  x2: {type: mux, sizes: [2, 2]}
  perfect1: &perfect
    type: closed_loop_predictor
    sample_time: 0.01
    robot: revolute
    g: 0.0
    kp: [1500.0, 250.0]
    kd: [300.0, 40.0]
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
    u_min: [-2.0, -0.5]
    u_max: [2.2, 2.1]
    y_min: [-2.0, -0.5]
    y_max: [2.2, 2.1]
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
    u_min: [0.94, -2.1]
    u_max: [5.14, 0.5]
    y_min: [0.94, -2.1]
    y_max: [5.14, 0.5]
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
    type: revolute_collision_rules
    d12: 2.0
    P_s: 0.05
    phi_s: 0.2
    rules: corrected
    rule_set: simplified
  coord: {type: master_slave_coordinator, sample_time: 0.01, master: 1}
  rates: {type: demux, sizes: 2}
  delays: {type: mux, sizes: 2}
  seven: {type: constant, value: 7.0}
  rule_less7: {type: sum, signs: "+-"}
  r48: {type: product, ops: "**"}
  dist:
    type: collision_distance
    sample_time: 0.01
    robots: revolute
    base2: [2.0, 0.0]
    radius1: 0.05
    radius2: 0.05
connections:
  - rates.y1 -> plan1.rate
  - rates.y2 -> plan2.rate
  - plan1.y -> servo1.r, nn1.u, perfect1.r
  - plan2.y -> servo2.r, nn2.u, perfect2.r
  - plan1.preview -> perfect1.preview
  - plan2.preview -> perfect2.preview
  - robot1.q -> servo1.y, nn1.y, dist.q1, x1.u1
  - robot2.q -> servo2.y, nn2.y, dist.q2, x2.u1
  - robot1.dq -> x1.u2
  - robot2.dq -> x2.u2
  - servo1.u -> torque1.u1
  - servo2.u -> torque2.u1
  - noise1.y -> torque1.u2
  - noise2.y -> torque2.u2
  - torque1.y -> robot1.tau
  - torque2.y -> robot2.tau
  - x1.y -> perfect1.x
  - x2.y -> perfect2.x
  - perfect1.y_hat -> both1.u1
  - perfect2.y_hat -> both2.u1
  - nn1.y_hat -> both1.u2
  - nn2.y_hat -> both2.u2
  - both1.y -> pick1.u
  - both2.y -> pick2.u
  - pick1.y -> rules.q1
  - pick2.y -> rules.q2
  - rules.detect -> coord.detect
  - plan1.delay -> delays.u1
  - plan2.delay -> delays.u2
  - delays.y -> coord.delay
  - coord.rate -> rates.u
  - rules.rule -> rule_less7.u1, r48.u1
  - seven.y -> rule_less7.u2
  - rule_less7.y -> r48.u2
log: [plan1.y, plan2.y, robot1.q, robot2.q, robot1.p, robot2.p, perfect1.y_hat, perfect2.y_hat, nn1.y_hat,
      nn2.y_hat, nn1.e, nn2.e, rules.detect, rules.rule, rules.Pc, rules.phic, rules.phi2, rules.dphi_s,
      rules.dP_s, coord.rate, coord.master, plan2.delay, plan1.delay, dist.distance, dist.min_distance,
      dist.collisions]
metrics:
  - {name: min_distance, kind: final, signal: dist.min_distance}
  - {name: samples_in_collision, kind: final, signal: dist.collisions}
  - {name: slave_delay, kind: final, signal: plan2.delay}
  - {name: master_delay, kind: final, signal: plan1.delay}
  - {name: track_err_q1_rms, kind: rmse, signal: robot1.q, reference: plan1.y, unit: samples, windows: [[0, 1000]]}
  - {name: nn2_err_2step_rms, kind: rmse, signal: "nn2.e[2]", unit: samples, windows: [[2100, 2700]]}
  - {name: final_master, kind: final, signal: coord.master}
  - {name: r48_fired, kind: max_abs, signal: r48.y}
  - {name: phic_mean, kind: mean, signal: rules.phic, unit: samples, windows: [[2350, 2420]]}
  - {name: detected_fraction, kind: mean, signal: "rules.detect[0]", unit: samples, windows: [[2350, 2420]]}
reproduce:
  experiment: "Ch. 6.4 two revolute robots, collision avoidance (seed Figs. 6.10-6.11)"
  cases:
    - label: "no coordinator"
      set: {coord.enabled: false}
      figures:
        - {metric: min_distance, note: "m, links 0.1 m thick; <= 0 is a collision"}
        - {metric: samples_in_collision}
    - label: "printed R4-7/R4-8, NN predictor (seed's set-up)"
      set: {rules.rules: printed}
      figures:
        - {metric: min_distance, note: "seed: avoided (Figs. 6.10-6.11), no figure"}
        - {metric: samples_in_collision}
        - {metric: slave_delay, note: "s"}
        - {metric: phic_mean, note: "rad, mean phi_c over 23.5-24.2 s, while robot 1's tip descends past the base line"}
        - {metric: detected_fraction, note: "fraction of the samples of 23.5-24.2 s with a predicted collision"}
        - {metric: r48_fired, note: "largest rule * (rule - 7) over the run: 8 if R4-8 ever fired, 0 if never (R4-7 gives 0)"}
    - label: "printed R4-7/R4-8, perfect predictor"
      set: {rules.rules: printed, pick1.indices: [2, 3], pick2.indices: [2, 3]}
      figures:
        - {metric: min_distance}
        - {metric: samples_in_collision}
        - {metric: slave_delay}
    - label: "corrected R4-7/R4-8, NN predictor"
      figures:
        - {metric: min_distance}
        - {metric: samples_in_collision}
        - {metric: slave_delay}
        - {metric: nn2_err_2step_rms, note: "rad, robot 2's 2-step q21 error over the joint motion"}
        - {metric: master_delay, note: "s"}
        - {metric: phic_mean}
        - {metric: detected_fraction}
        - {metric: r48_fired}
    - label: "corrected R4-7/R4-8, perfect predictor"
      set: {pick1.indices: [2, 3], pick2.indices: [2, 3]}
      figures:
        - {metric: min_distance}
        - {metric: samples_in_collision}
        - {metric: slave_delay}
    - label: "printed general rules R4-1..R4-6, NN predictor"
      set: {rules.rules: printed, rules.rule_set: general}
      figures:
        - {metric: min_distance}
        - {metric: samples_in_collision}
        - {metric: slave_delay}
    - label: "corrected general rules, NN predictor"
      set: {rules.rule_set: general}
      figures:
        - {metric: min_distance}
        - {metric: samples_in_collision}
        - {metric: slave_delay}
    - label: "printed R4-7/R4-8 but the Eq. 6.5/6.6 denominator corrected, NN predictor"
      set: {rules.rules: printed, rules.denominator: corrected}
      figures:
        - {metric: min_distance}
        - {metric: samples_in_collision}
        - {metric: slave_delay}
        - {metric: phic_mean, note: "rad, mean phi_c over 23.5-24.2 s, while robot 1's tip descends past the base line"}
        - {metric: detected_fraction, note: "fraction of the samples of 23.5-24.2 s with a predicted collision"}
    - label: "printed R4-7/R4-8 but the angular test corrected (no blind band), NN predictor"
      set: {rules.rules: printed, rules.angular_test: corrected}
      figures:
        - {metric: min_distance}
        - {metric: samples_in_collision}
        - {metric: slave_delay}
        - {metric: phic_mean}
        - {metric: detected_fraction}
    - label: "printed R4-7/R4-8 but the angle functions corrected (atan2), NN predictor"
      set: {rules.rules: printed, rules.angle_function: corrected}
      figures:
        - {metric: min_distance}
        - {metric: samples_in_collision}
        - {metric: slave_delay}
    - label: "corrected R4-7/R4-8 but the Eq. 6.5/6.6 denominator as printed, NN predictor"
      set: {rules.denominator: printed}
      figures:
        - {metric: min_distance}
        - {metric: samples_in_collision}
        - {metric: slave_delay}
        - {metric: phic_mean}
        - {metric: detected_fraction}
    - label: "printed general rules but the Eq. 6.5/6.6 denominator corrected, NN predictor"
      set: {rules.rules: printed, rules.rule_set: general, rules.denominator: corrected}
      figures:
        - {metric: min_distance}
        - {metric: samples_in_collision}
        - {metric: slave_delay}
    - label: "noise: no coordinator"
      set: {coord.enabled: false, noise1.variance: [400.0, 25.0], noise2.variance: [400.0, 25.0]}
      figures:
        - {metric: min_distance}
        - {metric: samples_in_collision}
    - label: "noise: printed R4-7/R4-8, NN predictor"
      set: {rules.rules: printed, noise1.variance: [400.0, 25.0], noise2.variance: [400.0, 25.0]}
      figures:
        - {metric: min_distance}
        - {metric: samples_in_collision}
        - {metric: slave_delay}
    - label: "noise: corrected R4-7/R4-8, NN predictor"
      set: {noise1.variance: [400.0, 25.0], noise2.variance: [400.0, 25.0]}
      figures:
        - {metric: min_distance}
        - {metric: samples_in_collision}
        - {metric: slave_delay}
    - label: "noise: corrected R4-7/R4-8, perfect predictor"
      set: {pick1.indices: [2, 3], pick2.indices: [2, 3], noise1.variance: [400.0, 25.0],
            noise2.variance: [400.0, 25.0]}
      figures:
        - {metric: min_distance}
        - {metric: samples_in_collision}
        - {metric: slave_delay}
    - label: "corrected R4-7/R4-8, NN predictor, slave's max_delay 0.5 s (role switch rule)"
      set: {coord.max_delay: 0.5}
      figures:
        - {metric: min_distance}
        - {metric: samples_in_collision}
        - {metric: slave_delay}
        - {metric: master_delay}
        - {metric: final_master, note: "robot that is master at the end (1 or 2)"}
  claims:
    - claim: "with R4-7/R4-8 as printed (phi_s 0.2 rad, P_s 0.05 m, 2-step predictions) robot 2 slows down and the collision is avoided, where without the KBC the robots collide"
      expected: fails
      source: "Sec. 6.4.4, Figs. 6.10-6.11"
      case: "printed R4-7/R4-8, NN predictor (seed's set-up)"
      holds_if:
        - [{case: "no coordinator", figure: min_distance}, "<=", 0.0]
        - [min_distance, ">", 0.0]
      note: "the single erratum that makes it fail is Eq. 6.5/6.6's denominator d12 - cos phi10 (for d12 - P10 cos phi10): it underestimates the colliding robot's angle, most where robot 1's tip descends past the line of the bases (phic_mean is lower, phi_c turns negative earlier and R4-7 gives way to R4-8), so the prediction stops being detected (detected_fraction) and robot 2 is released into robot 1; with only that switch corrected the claim holds (case 'printed R4-7/R4-8 but the Eq. 6.5/6.6 denominator corrected'), with only the blind band closed or only atan2 it still fails"
    - claim: "the same with R4-7/R4-8 corrected (one two-sided angular margin around the colliding angle)"
      source: "Sec. 6.4.4, Figs. 6.10-6.11"
      case: "corrected R4-7/R4-8, NN predictor"
      holds_if:
        - [{case: "no coordinator", figure: min_distance}, "<=", 0.0]
        - [min_distance, ">", 0.0]
    - claim: "robot 2 (the slave) is slowed down to avoid the collision while robot 1 keeps its plan (corrected R4-7/R4-8)"
      source: "Sec. 6.4, Fig. 6.10"
      case: "corrected R4-7/R4-8, NN predictor"
      holds_if:
        - [master_delay, "<", 0.01]
        - [slave_delay, ">", 0.0]
    - claim: "rule R4-8 is never met (Fig. 6.11: in regions 2-4 the conditions of R4-8 fail), with the rules as printed"
      source: "Sec. 6.4.4, Fig. 6.11"
      case: "printed R4-7/R4-8, NN predictor (seed's set-up)"
      holds_if: [[r48_fired, "<", 0.5]]
      expected: fails
      note: "R4-8 fires once robot 1's tip has passed below the line of the bases (phi_c < 0) while the held-back robot 2 is still inside the angular margin (plot 'which rule fires'); the seed's Fig. 6.11 ends its regions before that"
    - claim: "rule R4-8 is never met, with the corrected rules"
      source: "Sec. 6.4.4, Fig. 6.11; corrected reading"
      case: "corrected R4-7/R4-8, NN predictor"
      holds_if: [[r48_fired, "<", 0.5]]
      expected: fails
      note: "as with the printed rules: R4-8 fires after robot 1's tip has passed below the line of the bases (plot 'which rule fires')"
    - claim: "the general rules R4-1..R4-6 as printed detect the collision, and holding the slave avoids it"
      expected: fails
      source: "Sec. 6.4.2"
      case: "printed general rules R4-1..R4-6, NN predictor"
      holds_if:
        - [{case: "no coordinator", figure: min_distance}, "<=", 0.0]
        - [min_distance, ">", 0.0]
      note: "as with R4-7/R4-8 the single erratum is Eq. 6.5/6.6's denominator: with only it corrected the claim holds (case 'printed general rules but the Eq. 6.5/6.6 denominator corrected')"
    - claim: "the same with R4-7/R4-8 as printed except the Eq. 6.5/6.6 denominator (d12 - P10 cos phi10, d12 - L11 cos q11)"
      source: "Sec. 6.4.1, 6.4.4; one erratum corrected"
      case: "printed R4-7/R4-8 but the Eq. 6.5/6.6 denominator corrected, NN predictor"
      holds_if:
        - [{case: "no coordinator", figure: min_distance}, "<=", 0.0]
        - [min_distance, ">", 0.0]
    - claim: "the same with R4-7/R4-8 as printed except the angular test (one interval: the blind band closed)"
      expected: fails
      source: "Sec. 6.4.4; one erratum corrected"
      case: "printed R4-7/R4-8 but the angular test corrected (no blind band), NN predictor"
      holds_if:
        - [{case: "no coordinator", figure: min_distance}, "<=", 0.0]
        - [min_distance, ">", 0.0]
      note: "the blind band is not what makes the printed R4-7/R4-8 fail in this run: closing it alone leaves the collision (the printed denominator still lowers phi_c, phic_mean, and ends the detection, detected_fraction)"
    - claim: "the same with R4-7/R4-8 corrected except the Eq. 6.5/6.6 denominator as printed"
      expected: fails
      source: "Sec. 6.4.1, 6.4.4; one erratum as printed"
      case: "corrected R4-7/R4-8 but the Eq. 6.5/6.6 denominator as printed, NN predictor"
      holds_if:
        - [{case: "no coordinator", figure: min_distance}, "<=", 0.0]
        - [min_distance, ">", 0.0]
      note: "the printed denominator alone brings the collision back into the corrected rules"
    - claim: "the general rules R4-1..R4-6 as printed except the Eq. 6.5/6.6 denominator detect the collision, and holding the slave avoids it"
      source: "Sec. 6.4.2; one erratum corrected"
      case: "printed general rules but the Eq. 6.5/6.6 denominator corrected, NN predictor"
      holds_if:
        - [{case: "no coordinator", figure: min_distance}, "<=", 0.0]
        - [min_distance, ">", 0.0]
    - claim: "the same with the general rules corrected"
      source: "Sec. 6.4.2"
      case: "corrected general rules, NN predictor"
      holds_if:
        - [{case: "no coordinator", figure: min_distance}, "<=", 0.0]
        - [min_distance, ">", 0.0]
  plots:
    - title: "robot 2's joint angles and the distance between the arms: no KBC, printed and corrected R4-7/R4-8"
      seed_figure: "Fig. 6.10"
      cases: ["no coordinator", "printed R4-7/R4-8, NN predictor (seed's set-up)", "corrected R4-7/R4-8, NN predictor"]
      panels: ["robot2.q[0]", "robot2.q[1]", "dist.distance"]
      window: [20.5, 28.5]
    - title: "corrected R4-7/R4-8: margins, colliding angle, detection, slave's plan rate"
      seed_figure: "Fig. 6.11"
      cases: ["corrected R4-7/R4-8, NN predictor"]
      panels: [["rules.dphi_s", "rules.phic"], "rules.dP_s", ["rules.detect", "coord.rate[1]"]]
      window: [21.0, 26.5]
    - title: "the single erratum: Eq. 6.5/6.6's printed denominator shrinks the colliding angle phi_c; R4-7/R4-8 as printed, with only the denominator corrected, with only the blind band closed"
      seed_figure: "Fig. 6.11"
      cases: ["printed R4-7/R4-8, NN predictor (seed's set-up)", "printed R4-7/R4-8 but the Eq. 6.5/6.6 denominator corrected, NN predictor", "printed R4-7/R4-8 but the angular test corrected (no blind band), NN predictor"]
      panels: ["rules.phic", "rules.detect[0]", "dist.distance"]
      window: [20.5, 25.5]
    - title: "which rule fires (7: R4-7, 8: R4-8) and the colliding angle phi_c, printed and corrected R4-7/R4-8"
      seed_figure: "Fig. 6.11"
      cases: ["printed R4-7/R4-8, NN predictor (seed's set-up)", "corrected R4-7/R4-8, NN predictor"]
      panels: ["rules.rule", "rules.phic", "dist.distance"]
      window: [21.0, 26.0]
