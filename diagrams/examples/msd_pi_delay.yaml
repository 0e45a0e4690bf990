name: msd_pi_delay
description: >
  A mass-spring-damper 1/(s^2 + 2 s + 4) (unit mass, damping 2 N s/m, stiffness 4 N/m; force in
  N, position in m) under a discrete PI controller (kp = 4 N/m, ki = 4 N/(m s), Ts = 50 ms,
  backward-Euler integral) whose output reaches the plant after a computing delay: `cdelay`
  carries the part of the delay below Ts and `hold` (a pure delay of n samples) the whole
  samples. `coordsim report` linearises the loop from the blocks' equations, broken at
  `cdelay`, and gives its margins: the exact sampled-data delay margin (ZOH, fractional delay),
  the continuous one, gain and phase margins; the cross-check simulates the diagram just below
  and above the sampled-data margin and compares. The default run: a unit step of the set-point
  at t = 0 with a 20 ms computing delay.
simulation: {duration: 20.0, max_step: 0.005}
blocks:
  setpoint: {type: step, step_time: 0.0, final: 1.0}
  pi: {type: pid, sample_time: 0.05, kp: 4.0, ki: 4.0}
  hold: {type: delay, sample_time: 0.05, n: 0, size: 1}
  cdelay: {type: computing_delay, sample_time: 0.05, delay: 0.02}
  plant: {type: transfer_function, num: [1.0], den: [1.0, 2.0, 4.0]}
connections:
  - setpoint.y -> pi.r
  - plant.y -> pi.y
  - pi.u -> hold.u
  - hold.y -> cdelay.u
  - cdelay.y -> plant.u
log: [setpoint.y, plant.y, pi.u, cdelay.y]
metrics:
  - {name: iae_proxy, kind: rmse, signal: plant.y, reference: setpoint.y}
analysis:
  loops:
    - {name: "PI on the mass-spring-damper", break_at: cdelay, operating_point: initial}
  delay: {fraction: cdelay.delay, samples: hold.n}
  cross_check:
    signal: plant.y
    reference: setpoint.y
    below: 0.97
    above: 1.03
  realtime: false
