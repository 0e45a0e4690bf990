name: pendulum_ode
description: >
  A plant given by expressions (the 'ode' block): a damped pendulum under a discrete PD
  controller holding it at 1 rad, integrated with CVODES.
simulation: {duration: 5.0, solver: cvodes}
blocks:
  ref: {type: constant, value: 1.0}
  ctrl: {type: pid, sample_time: 0.01, kp: 40.0, kd: 8.0}
  pendulum:
    type: ode
    states: [theta, omega]
    inputs: [torque]
    parameters: {g: 9.81, l: 1.0, b: 0.2}
    rhs: ["omega", "-g/l*sin(theta) - b*omega + torque"]
    outputs: {angle: theta}
    x0: [0.0, 0.0]
connections:
  - ref.y -> ctrl.r
  - pendulum.angle -> ctrl.y
  - ctrl.u -> pendulum.torque
metrics:
  - {name: final_error, kind: final, signal: pendulum.angle, reference: ref.y}
