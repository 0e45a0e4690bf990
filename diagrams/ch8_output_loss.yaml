name: ch8_output_loss
description: >
  Seed Ch. 8.4-8.5, the loss problem (Tables 8.2 and 8.4): ten consecutive control outputs are
  lost (not updated: the previous value is held) after the object reached its maximum or minimum
  velocity, on two 2-link arms (Table 3.1) rigidly holding a 5 kg object (Appendix A,
  Eq. 5.5), each arm under its own computed-torque servo with gain group 1 of Table 8.1
  (Kp 157.90, KD 18.85, Ts = 10 ms) and the exact single-arm model (the servos know nothing of
  the object). The coordinators (KBC of Ch. 5, NNBC of Ch. 7) for two arms are not diagrams yet,
  so only the tables' "without the KBC / NNBC" column is reproduced here; with no coordinator the
  lost outputs are those of the servos: `cdelay` holds both arms' torques. The cost is Eq. 8.24,
  J = (1/N) sum_k (E_I^T E_I + E_e^T E_e) over samples 1000-1999, with E_I = (f1 - f2)/2 the
  internal force and E_e = f_ext,d - (f1 + f2) the external-force error, f_ext,d = m (a_d + [0, g])
  the force that moves the object along its plan (the seed's J equals the sum of the squared
  window-2 RMS figures of its Table 5.1). Not given by the seed and chosen here: arm bases 2 m
  apart, the object at height 1 m moving in X from 0.5 to 1.5 m in 5 s and back in the next 5 s
  (cycloidal profile, repeated; both arms form an L at mid-stroke), elbow branches q12 < 0 and
  q22 > 0 (Sec. 7.7), g = 9.81 m/s^2, the arms starting at rest on the plan, RK4 with 1 ms
  substeps. The desired joint trajectories are the inverse kinematics of the object plan, written
  out in `plan` (its parameters x0, D, T, h, b, L1, L2 must match `object`), with their rates and
  accelerations differentiated symbolically. The loss instants are the plan's: maximum velocity
  (+0.4 m/s) at t = 12.5 s and minimum velocity (-0.4 m/s) at t = 17.5 s, the middles of the
  forward and return strokes of the second cycle; the other reading of "minimum velocity" (rest,
  at the end of the stroke, t = 15 s) is a further case. The mass (5 kg) appears in `object` and
  in `f_ext_d`, g in `object` and `gravity`: change them together. `simulation.jit: off`: the
  symbolic inverse kinematics make C compilation slow (about 40 s) against a 1.5 s VM run.
simulation: {duration: 20.0, max_step: 0.001, jit: "off"}
blocks:
  plan:
    type: expression
    derivatives: 2
    parameters: {x0: 0.5, D: 1.0, T: 5.0, h: 1.0, b: 2.0, L1: 1.0, L2: 1.0}
    units: {p: m, q1: rad, q2: rad}
    outputs:
      p: ["x0 + D*if_else(fmod(t, 2*T) < T, fmod(t, 2*T)/T - sin(2*pi*fmod(t, 2*T)/T)/(2*pi), 2 - fmod(t, 2*T)/T + sin(2*pi*fmod(t, 2*T)/T)/(2*pi))", "h"]
      q1:
        - "atan2(h, x0 + D*if_else(fmod(t, 2*T) < T, fmod(t, 2*T)/T - sin(2*pi*fmod(t, 2*T)/T)/(2*pi), 2 - fmod(t, 2*T)/T + sin(2*pi*fmod(t, 2*T)/T)/(2*pi))) - atan2(L2*sin(-acos(((x0 + D*if_else(fmod(t, 2*T) < T, fmod(t, 2*T)/T - sin(2*pi*fmod(t, 2*T)/T)/(2*pi), 2 - fmod(t, 2*T)/T + sin(2*pi*fmod(t, 2*T)/T)/(2*pi)))**2 + h**2 - L1**2 - L2**2)/(2*L1*L2))), L1 + L2*cos(-acos(((x0 + D*if_else(fmod(t, 2*T) < T, fmod(t, 2*T)/T - sin(2*pi*fmod(t, 2*T)/T)/(2*pi), 2 - fmod(t, 2*T)/T + sin(2*pi*fmod(t, 2*T)/T)/(2*pi)))**2 + h**2 - L1**2 - L2**2)/(2*L1*L2))))"
        - "-acos(((x0 + D*if_else(fmod(t, 2*T) < T, fmod(t, 2*T)/T - sin(2*pi*fmod(t, 2*T)/T)/(2*pi), 2 - fmod(t, 2*T)/T + sin(2*pi*fmod(t, 2*T)/T)/(2*pi)))**2 + h**2 - L1**2 - L2**2)/(2*L1*L2))"
      q2:
        - "atan2(h, x0 + D*if_else(fmod(t, 2*T) < T, fmod(t, 2*T)/T - sin(2*pi*fmod(t, 2*T)/T)/(2*pi), 2 - fmod(t, 2*T)/T + sin(2*pi*fmod(t, 2*T)/T)/(2*pi)) - b) - atan2(L2*sin(acos(((x0 + D*if_else(fmod(t, 2*T) < T, fmod(t, 2*T)/T - sin(2*pi*fmod(t, 2*T)/T)/(2*pi), 2 - fmod(t, 2*T)/T + sin(2*pi*fmod(t, 2*T)/T)/(2*pi)) - b)**2 + h**2 - L1**2 - L2**2)/(2*L1*L2))), L1 + L2*cos(acos(((x0 + D*if_else(fmod(t, 2*T) < T, fmod(t, 2*T)/T - sin(2*pi*fmod(t, 2*T)/T)/(2*pi), 2 - fmod(t, 2*T)/T + sin(2*pi*fmod(t, 2*T)/T)/(2*pi)) - b)**2 + h**2 - L1**2 - L2**2)/(2*L1*L2))))"
        - "acos(((x0 + D*if_else(fmod(t, 2*T) < T, fmod(t, 2*T)/T - sin(2*pi*fmod(t, 2*T)/T)/(2*pi), 2 - fmod(t, 2*T)/T + sin(2*pi*fmod(t, 2*T)/T)/(2*pi)) - b)**2 + h**2 - L1**2 - L2**2)/(2*L1*L2))"

  servo1: {type: computed_torque, sample_time: 0.01, kp: 157.90, kd: 18.85}
  servo2: {type: computed_torque, sample_time: 0.01, kp: 157.90, kd: 18.85}
  torques: {type: mux, sizes: [2, 2]}
  cdelay: {type: computing_delay, sample_time: 0.01, size: 4, delay: 0.0}
  split: {type: demux, sizes: [2, 2]}
  object: {type: two_arm_object, base_distance: 2.0, mass: 5.0, g: 9.81, p0: [0.5, 1.0]}
  gravity: {type: constant, value: [0.0, 9.81]}
  accel: {type: sum, signs: "++", size: 2}
  f_ext_d: {type: gain, k: 5.0, size: 2}
  e_ext: {type: sum, signs: "+-", size: 2}
  errors: {type: mux, sizes: [2, 2]}
  err_sq: {type: product, ops: "**", size: 4}
  cost: {type: gain, k: [[1.0, 1.0, 1.0, 1.0]]}
connections:
  - plan.q1 -> servo1.qd
  - plan.q1_dot -> servo1.dqd
  - plan.q1_ddot -> servo1.ddqd
  - plan.q2 -> servo2.qd
  - plan.q2_dot -> servo2.dqd
  - plan.q2_ddot -> servo2.ddqd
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
  - plan.p_ddot -> accel.u1
  - gravity.y -> accel.u2
  - accel.y -> f_ext_d.u
  - f_ext_d.y -> e_ext.u1
  - object.f_ext -> e_ext.u2
  - object.f_int -> errors.u1
  - e_ext.y -> errors.u2
  - errors.y -> err_sq.u1, err_sq.u2
  - err_sq.y -> cost.u
log: [plan.p, plan.p_dot, object.p, object.f_int, e_ext.y, cdelay.lost, cost.y]
metrics:
  - {name: J, kind: mean, signal: cost.y, unit: samples, sample_time: 0.01, windows: [[1000, 2000]]}
  - {name: rms_f_int, kind: rmse, signal: object.f_int, unit: samples, sample_time: 0.01, windows: [[1000, 2000]]}
  - {name: rms_e_ext, kind: rmse, signal: e_ext.y, unit: samples, sample_time: 0.01, windows: [[1000, 2000]]}
  - {name: rms_position, kind: rmse, signal: object.p, reference: plan.p, unit: samples, sample_time: 0.01, windows: [[1000, 2000]]}
analysis:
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
        - {metric: rms_f_int, index: 0, label: "rms_f_int X", seed: 9.57130, source: "Table 5.1, samples 1001-2000, without KBC"}
        - {metric: rms_f_int, index: 1, label: "rms_f_int Y", seed: 0.92339, source: "Table 5.1, samples 1001-2000, without KBC"}
        - {metric: rms_e_ext, index: 0, label: "rms_e_ext X", seed: 0.34883, source: "Table 5.1, samples 1001-2000, without KBC"}
        - {metric: rms_position, index: 0, label: "rms_position X", seed: 0.03509, source: "Table 5.1, samples 1001-2000, without KBC",
           note: "not reproduced by this or any pose variant tried"}
    - label: "10 outputs lost at maximum velocity"
      set: {cdelay.loss_start: 12.5, cdelay.loss_count: 10}
      figures:
        - {metric: J, seed: 92.670, source: "Tables 8.2 and 8.4, without the KBC / NNBC"}
    - label: "10 outputs lost at minimum velocity"
      set: {cdelay.loss_start: 17.5, cdelay.loss_count: 10}
      figures:
        - {metric: J, seed: 92.678, source: "Tables 8.2 and 8.4, without the KBC / NNBC"}
