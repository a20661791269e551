diagram: broken
blocks:
  gain:
    type: Gain
   params: {k: 2}
