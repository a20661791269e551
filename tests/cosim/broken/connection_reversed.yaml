diagram: broken
blocks:
  src: {type: Constant}
  gain: {type: Gain}
connections:
  - [gain.u, src.y]
