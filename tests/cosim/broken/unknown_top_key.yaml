diagram: broken
blocks:
  src: {type: Constant}
simulaton:
  t_end: 1.0
