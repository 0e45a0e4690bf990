name: pi_first_order
description: A continuous first-order plant under a discrete PI controller (ZOH); step set-point.
simulation: {duration: 5.0, max_step: 0.01}
blocks:
  ref: {type: step, step_time: 0.5, final: 1.0}
  ctrl: {type: pid, sample_time: 0.1, kp: 3.0, ki: 2.0}
  plant: {type: transfer_function, num: [1.0], den: [0.5, 1.0]}
connections:
  - ref.y -> ctrl.r
  - plant.y -> ctrl.y
  - ctrl.u -> plant.u
metrics:
  - {name: rmse, kind: rmse, signal: plant.y, reference: ref.y}
  - {name: final_error, kind: final, signal: plant.y, reference: ref.y}
