diagram: broken
blocks:
  a: {type: Constant}
  total:
    type: Sum
connections:
  - [a.y, total.u1]
