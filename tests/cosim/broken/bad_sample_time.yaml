diagram: broken
blocks:
  src: {type: Constant}
  gain:
    type: Gain
    sample_time: constant
connections:
  - [src.y, gain.u]
