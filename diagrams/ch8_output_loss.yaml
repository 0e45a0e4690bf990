name: ch8_output_loss
description: >
  Seed Ch. 8.4-8.5, the loss problem (Tables 8.2 and 8.4): ten consecutive control outputs are
  lost (not updated: the previous value is held) after the object reached its maximum or minimum
  velocity, on two 2-link arms (Table 3.1) rigidly holding a 5 kg object (Appendix A,
  Eq. 5.5), each arm under its own computed-torque servo with gain group 1 of Table 8.1
  (Kp 157.90, KD 18.85, Ts = 10 ms) and the exact single-arm model (the servos know nothing of
  the object). Only the tables' "without the KBC / NNBC" column is reproduced here: with no
  coordinator the lost outputs are those of the servos, and `cdelay` holds both arms' torques
  (the coordinated columns are ch8_two_robots, with the loss element on the coordinated output). The cost is Eq. 8.24,
  J = (1/N) sum_k (E_I^T E_I + E_e^T E_e) over samples 1000-1999, with E_I = (f1 - f2)/2 the
  internal force and E_e = f_ext,d - (f1 + f2) the external-force error, f_ext,d = m (a_d + [0, g])
  the force that moves the object along its plan (the seed's J equals the sum of the squared
  window-2 RMS figures of its Table 5.1). Not given by the seed and chosen here: arm bases 2 m
  apart, the object at height 1 m moving in X from 0.5 to 1.5 m in 5 s and back in the next 5 s
  (cycloidal profile, repeated; both arms form an L at mid-stroke), elbow branches q12 < 0 and
  q22 > 0 (Sec. 7.7), g = 9.81 m/s^2, the arms starting at rest on the plan, RK4 with 1 ms
  substeps. The servo level is the one of parts/two_arm_servo.yaml (inverse kinematics of the
  object plan, two computed-torque servos, the closed chain), written out here because the
  lost outputs sit between the servos and the arms. The loss instants are the plan's: maximum
  velocity (+0.4 m/s) at t = 12.5 s and minimum velocity (-0.4 m/s) at t = 17.5 s, the middles
  of the forward and return strokes of the second cycle; the other reading of "minimum
  velocity" (rest, at the end of the stroke, t = 15 s) is a further case. The mass (5 kg) is
  set in `object` and `forces`: change them together. `simulation.jit: off`: a first C
  compilation of the closed chain takes about 18 s against a 1 s run on the CasADi VM, and
  every loss pattern is its own configuration.
simulation: {duration: 20.0, max_step: 0.001, jit: "off"}
blocks:
  trajectory: {type: move, start: [0.5, 1.0], end: [1.5, 1.0], t1: 5.0, repeat_period: 10.0,
               profile: cycloidal, unit: m, sample_time: 0.01}
  ik: {type: object_trajectory_ik, sample_time: 0.01, base_distance: 2.0, elbow1: -1, elbow2: 1}
  servo1: {type: computed_torque, sample_time: 0.01, kp: 157.90, kd: 18.85}
  servo2: {type: computed_torque, sample_time: 0.01, kp: 157.90, kd: 18.85}
  torques: {type: mux, sizes: [2, 2]}
  cdelay: {type: computing_delay, sample_time: 0.01, size: 4, delay: 0.0}
  split: {type: demux, sizes: [2, 2]}
  object: {type: two_arm_object, base_distance: 2.0, mass: 5.0, p0: [0.5, 1.0], elbow1: -1, elbow2: 1}
  forces: {type: force_sharing, mass: 5.0, sample_time: 0.01}
  e_ext: {type: sum, signs: "+-", size: 2}
  errors: {type: mux, sizes: [2, 2]}
  err_sq: {type: product, ops: "**", size: 4}
  cost: {type: gain, k: [[1.0, 1.0, 1.0, 1.0]]}
connections:
  - trajectory.y -> ik.p
  - trajectory.dy -> ik.v
  - trajectory.ddy -> ik.a, forces.a
  - ik.qd1 -> servo1.qd
  - ik.dqd1 -> servo1.dqd
  - ik.ddqd1 -> servo1.ddqd
  - ik.qd2 -> servo2.qd
  - ik.dqd2 -> servo2.dqd
  - ik.ddqd2 -> servo2.ddqd
  - object.q1 -> servo1.q
  - object.dq1 -> servo1.dq
  - object.q2 -> servo2.q
  - object.dq2 -> servo2.dq
  - servo1.tau -> torques.u1
  - servo2.tau -> torques.u2
  - torques.y -> cdelay.u
  - cdelay.y -> split.u
  - split.y1 -> object.tau1
  - split.y2 -> object.tau2
  - forces.f_d -> e_ext.u1
  - object.f_ext -> e_ext.u2
  - object.f_int -> errors.u1
  - e_ext.y -> errors.u2
  - errors.y -> err_sq.u1, err_sq.u2
  - err_sq.y -> cost.u
log: [trajectory.y, trajectory.dy, object.p, object.f_int, e_ext.y, cdelay.lost, cost.y]
metrics:
  - {name: J, kind: mean, signal: cost.y, unit: samples, sample_time: 0.01, windows: [[1000, 2000]]}
  - {name: rms_f_int, kind: rmse, signal: object.f_int, unit: samples, sample_time: 0.01, windows: [[1000, 2000]]}
  - {name: rms_e_ext, kind: rmse, signal: e_ext.y, unit: samples, sample_time: 0.01, windows: [[1000, 2000]]}
  - {name: rms_position, kind: rmse, signal: object.p, reference: trajectory.y, unit: samples, sample_time: 0.01, windows: [[1000, 2000]]}
analysis:
  # the loop is linearised at the initial state with gravity off (at rest on the plan: an equilibrium);
  # the servos' single-arm models do not know the object, so the loop is not the seed's double integrator
  operating_point: {at: initial, set: {object.g: 0.0, servo1.g: 0.0, servo2.g: 0.0}}
  loops:
    - {name: "group 1 (both arms)", block: servo1, alpha: 0.1, seed_bound: 0.0530}
  losses:
    metric: J
    variants:
      - {label: "without coordinator"}
    cases:
      - {label: "no output loss", seed: [92.584]}
      - {label: "lose 10 outputs at the point of maximum velocity (t = 12.5 s)",
         set: {cdelay.loss_start: 12.5, cdelay.loss_count: 10}, seed: [92.670]}
      - {label: "lose 10 outputs at the point of minimum velocity (t = 17.5 s)",
         set: {cdelay.loss_start: 17.5, cdelay.loss_count: 10}, seed: [92.678]}
      - {label: "lose 10 outputs at rest, end of the stroke (t = 15 s; other reading)",
         set: {cdelay.loss_start: 15.0, cdelay.loss_count: 10}}
reproduce:
  experiment: "Ch. 8.4-8.5 ten lost outputs, two arms holding a 5 kg object, no coordinator (seed Tables 8.2, 8.4, 5.1)"
  cases:
    - label: "no output loss"
      figures:
        - {metric: J, seed: 92.584, source: "Tables 8.2 and 8.4, without the KBC / NNBC"}
        - {metric: rms_f_int, element: 0, label: "rms_f_int X", seed: 9.57130, source: "Table 5.1, samples 1001-2000, without KBC"}
        - {metric: rms_f_int, element: 1, label: "rms_f_int Y", seed: 0.92339, source: "Table 5.1, samples 1001-2000, without KBC"}
        - {metric: rms_e_ext, element: 0, label: "rms_e_ext X", seed: 0.34883, source: "Table 5.1, samples 1001-2000, without KBC"}
        - {metric: rms_position, element: 0, label: "rms_position X", seed: 0.03509, source: "Table 5.1, samples 1001-2000, without KBC",
           note: "not reproduced by this or any pose variant tried"}
    - label: "10 outputs lost at maximum velocity"
      set: {cdelay.loss_start: 12.5, cdelay.loss_count: 10}
      figures:
        - {metric: J, relative_to: "no output loss", label: "J reduction vs no loss (%)"}
        - {metric: J, seed: 92.670, source: "Tables 8.2 and 8.4, without the KBC / NNBC"}
    - label: "10 outputs lost at minimum velocity"
      set: {cdelay.loss_start: 17.5, cdelay.loss_count: 10}
      figures:
        - {metric: J, relative_to: "no output loss", label: "J reduction vs no loss (%)"}
        - {metric: J, seed: 92.678, source: "Tables 8.2 and 8.4, without the KBC / NNBC"}
  claims:
    - claim: "losing ten outputs raises the cost a little (Tables 8.2/8.4 without the coordinator: 92.584 -> 92.670 at maximum, 92.678 at minimum velocity)"
      source: "Tables 8.2, 8.4"
      holds_if:
        - [{case: "10 outputs lost at maximum velocity", figure: J}, ">", {case: "no output loss", figure: J}]
        - [{case: "10 outputs lost at minimum velocity", figure: J}, ">", {case: "no output loss", figure: J}]
    - claim: "the servo-level system is not sensitive to the loss problem (here: ten lost outputs change J by less than 1 %)"
      source: "Sec. 8.4 (Table 8.2, with [SC88]: PID-type controllers are not sensitive to the loss problem)"
      holds_if:
        - [{case: "10 outputs lost at maximum velocity", figure: "J reduction vs no loss (%)"}, ">", -1.0]
        - [{case: "10 outputs lost at maximum velocity", figure: "J reduction vs no loss (%)"}, "<", 1.0]
        - [{case: "10 outputs lost at minimum velocity", figure: "J reduction vs no loss (%)"}, ">", -1.0]
        - [{case: "10 outputs lost at minimum velocity", figure: "J reduction vs no loss (%)"}, "<", 1.0]
      note: "only the seed's uncoordinated column is reproduced here; the KBC and NNBC columns and their claims are in ch8_two_robots"
  plots:
    - title: "internal force, external-force error, lost outputs at the two loss instants"
      seed_figure: "Table 8.2"
      note: "the seed gives no plot of the loss runs"
      cases: ["no output loss", "10 outputs lost at maximum velocity", "10 outputs lost at minimum velocity"]
      panels: ["object.f_int[0]", "e_ext.y[0]", "cdelay.lost"]
      window: [12.0, 19.0]
