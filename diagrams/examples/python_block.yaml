name: python_block
description: >
  The escape hatch: a discrete controller written as plain Python functions
  (python_block_fns.py). The run takes the interpreted path and says so.
simulation: {duration: 3.0, max_step: 0.01}
blocks:
  ref: {type: step, step_time: 0.2, final: 1.0}
  err: {type: sum, signs: "+-"}
  ctrl:
    type: python
    sample_time: 0.1
    module: python_block_fns.py
    outputs_fn: outputs
    update_fn: update
    inputs: {e: 1}
    outputs: {u: 1}
    state0: [0.0]
  plant: {type: transfer_function, num: [1.0], den: [0.5, 1.0]}
connections:
  - ref.y -> err.u1
  - plant.y -> err.u2
  - err.y -> ctrl.e
  - ctrl.u -> plant.u
metrics:
  - {name: rmse, kind: rmse, signal: plant.y, reference: ref.y}
