name: multirate
description: >
  Two discrete rates on one base tick (gcd of 0.02 s and 0.05 s = 0.01 s): a fast sampler and a
  slow one see the same sine; outputs are held between their hits.
simulation: {duration: 1.0}
blocks:
  s: {type: sine, amplitude: 1.0, frequency: 1.0}
  fast: {type: gain, k: 1.0, sample_time: 0.02}
  slow: {type: gain, k: 1.0, sample_time: 0.05}
connections:
  - s.y -> fast.u
  - s.y -> slow.u
metrics:
  - {name: hold_error_fast, kind: rmse, signal: fast.y, reference: s.y}
  - {name: hold_error_slow, kind: rmse, signal: slow.y, reference: s.y}
