# A sampled PI loop with a random computing delay xi ~ U(low, high) per sample (seed Ch. 8),
# shared by the batch, sweep and Dask tests.
name: delay_loop
simulation: {duration: 3.0, max_step: 0.005, divergence_bound: 1.0e+6}
blocks:
  ref: {type: constant, value: 1.0}
  ctrl: {type: pid, sample_time: 0.1, kp: 4.0, ki: 1.0}
  delay: {type: computing_delay, sample_time: 0.1, distribution: uniform, low: 0.0, high: 0.09}
  plant: {type: state_space, A: [[0.0, 1.0], [-2.0, -0.5]], B: [[0.0], [1.0]], C: [[1.0, 0.0]]}
connections:
  - ref.y -> ctrl.r
  - plant.y -> ctrl.y
  - ctrl.u -> delay.u
  - delay.y -> plant.u
metrics:
  - {name: rmse, kind: rmse, signal: plant.y, reference: ref.y}
  - {name: J, kind: mean_square, signal: plant.y, reference: ref.y, windows: [[1.0, 3.0]]}
