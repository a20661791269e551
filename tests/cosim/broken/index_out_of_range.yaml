diagram: broken
blocks:
  src: {type: Constant, params: {value: [1, 2]}}
  gain: {type: Gain}
connections:
  - ["src.y[2]", gain.u]
