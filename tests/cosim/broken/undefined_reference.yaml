diagram: broken
parameters:
  gain_value: 2.0
blocks:
  src: {type: Constant}
  gain:
    type: Gain
    params: {k: "${gain_valu}"}
connections:
  - [src.y, gain.u]
