diagram: broken
blocks:
  src: {type: Constant}
  gain:
    type: Gian
connections:
  - [src.y, gain.u]
