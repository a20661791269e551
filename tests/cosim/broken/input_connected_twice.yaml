diagram: broken
blocks:
  a: {type: Constant}
  b: {type: Constant}
  gain: {type: Gain}
connections:
  - [a.y, gain.u]
  - [b.y, gain.u]
