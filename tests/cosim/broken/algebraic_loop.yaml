diagram: broken
blocks:
  ref: {type: Constant}
  error: {type: Sum, params: {signs: "+-"}}
  gain: {type: Gain, params: {k: 2}}
connections:
  - [ref.y, error.u1]
  - [error.y, gain.u]
  - [gain.y, error.u2]
simulation: {loop_solver: none}
