diagram: broken
blocks:
  src: {type: Constant}
  gain:
    type: Gain
    params: {k: fast}
connections:
  - [src.y, gain.u]
