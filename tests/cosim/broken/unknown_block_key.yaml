diagram: broken
blocks:
  src:
    type: Constant
    parms: {value: 2.0}
