name: noisy_armax
description: >
  Seeded process noise: an ARMAX plant with coloured noise (Eq. 7.21 form, R = 0.5) in open
  loop; the same seed gives the same run bit for bit (try --seed 2).
simulation: {duration: 1592, seed: 3}
blocks:
  u: {type: constant, value: 0.0}
  plant:
    type: armax
    sample_time: 8.0
    a: [1.0, -0.45181, -0.47546]
    b: [-0.04560, -0.00404]
    c: [1.0, -0.35740, -0.03392]
    delay: 18
    noise_variance: 0.5
connections:
  - u.y -> plant.u
metrics:
  - {name: noise_rms, kind: rmse, signal: plant.noise}
  - {name: y_rms_windows, kind: rmse, signal: plant.y, unit: samples, windows: [[0, 100], [100, 200]]}
