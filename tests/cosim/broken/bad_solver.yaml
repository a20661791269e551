diagram: broken
blocks:
  src: {type: Constant}
simulation:
  t_end: 1.0
  solver: rk5
