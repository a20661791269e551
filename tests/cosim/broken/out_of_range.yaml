diagram: broken
blocks:
  wave:
    type: Sine
    params:
      amplitude: 1.0
      frequency_hz: -3.0
