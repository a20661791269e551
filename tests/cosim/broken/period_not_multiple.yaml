diagram: broken
blocks:
  src: {type: Sine}
  hold:
    type: ZeroOrderHold
    params: {period: 0.0015}
connections:
  - [src.y, hold.u]
simulation: {t_end: 1.0, step: 0.001}
