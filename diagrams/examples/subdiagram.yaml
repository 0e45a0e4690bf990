name: subdiagram
description: >
  Hierarchy: two servo loops from one sub-diagram file; a coordinator level above them only
  changes their reference inputs (here a fixed offset between the two).
simulation: {duration: 5.0, max_step: 0.01}
blocks:
  ref: {type: sine, amplitude: 1.0, frequency: 0.2}
  offset: {type: constant, value: 0.5}
  ref2: {type: sum, signs: "++"}
  axis1: {type: diagram, file: parts/servo_loop.yaml}
  axis2: {type: diagram, file: parts/servo_loop.yaml, set: {ctrl.kp: 5.0}}
connections:
  - ref.y -> axis1.r
  - ref.y -> ref2.u1
  - offset.y -> ref2.u2
  - ref2.y -> axis2.r
log: [ref.y, axis1.y, axis2.y]
metrics:
  - {name: rmse_axis1, kind: rmse, signal: axis1.y, reference: ref.y}
  - {name: rmse_axis2, kind: rmse, signal: axis2.y, reference: ref2.y}
