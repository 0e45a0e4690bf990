name: ch7_thermal_pi
description: >
  Seed Ch. 7.5: middle-point temperature of a once-through boiler, ARMAX model Eq. (7.21)
  (Ts = 8 s, pure delay d0 = 18 samples), actuator dead zone + saturation Eq. (7.22)
  (dead zone 5, U = +-10), under the seed's comparison PI controller (Kp = 2.2, KI = 0.3).
  Not given by the seed and chosen here: the set-point (square wave +-4, period 1000 samples =
  8000 s; with |u| <= 10 and DC gain -0.68 the plant cannot exceed |y| = 6.8), the PI's discrete form (position form u(k) = Kp e(k) + KI sum_{j<=k} e(j), i.e. KI per
  sample, with e = y - r because the plant's DC gain is negative, -0.68), and the noise seed.
  Set boiler.noise_variance to 0.5 for the seed's noisy case (R = 0.5).
simulation:
  duration: 31992      # 4000 samples of 8 s: t = 0 ... 31992 s
  seed: 1
blocks:
  setpoint: {type: square, amplitude: 4.0, period: 8000.0, sample_time: 8.0}
  pi:
    type: pid
    sample_time: 8.0
    kp: 2.2
    ki: 0.3
    gain_form: sample
    integrator: backward
    sign: -1
    anti_windup: false
  actuator: {type: dead_zone_saturation, dead_zone: 5.0, u_min: -10.0, u_max: 10.0}
  boiler:
    type: armax
    sample_time: 8.0
    a: [1.0, -0.45181, -0.47546]
    b: [-0.04560, -0.00404]
    c: [1.0, -0.35740, -0.03392]
    delay: 18
    noise_variance: 0.0
connections:
  - setpoint.y -> pi.r
  - boiler.y -> pi.y
  - pi.u -> actuator.u
  - actuator.y -> boiler.u
log: [setpoint.y, boiler.y, pi.u, actuator.y]
metrics:
  - {name: rmse_y, kind: rmse, signal: boiler.y, reference: setpoint.y}
  - {name: rmse_y_windows, kind: rmse, signal: boiler.y, reference: setpoint.y, unit: samples,
     windows: [[0, 2000], [2000, 4000]]}
  - {name: max_abs_u, kind: max_abs, signal: pi.u}
