diagram: broken
blocks:
  src: {type: Constant}
  src: {type: Step}
