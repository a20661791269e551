diagram: broken
blocks:
  src: {type: Constant}
  gain:
    type: Gain
    params:
      kk: 2.0
connections:
  - [src.y, gain.u]
