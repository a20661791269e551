diagram: broken
blocks:
  src: {type: Constant}
  gain: {type: Gain}
connections:
  - [src, gain.u]
