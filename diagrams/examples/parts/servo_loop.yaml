name: servo_loop
description: >
  A servo loop (PI + continuous plant) used as a sub-diagram by subdiagram.yaml; it exposes
  the reference input r and the plant output y.
blocks:
  ctrl: {type: pid, sample_time: 0.1, kp: 3.0, ki: 2.0}
  plant: {type: transfer_function, num: [1.0], den: [0.5, 1.0]}
connections:
  - plant.y -> ctrl.y
  - ctrl.u -> plant.u
inputs: {r: [ctrl.r]}
outputs: {y: plant.y}
