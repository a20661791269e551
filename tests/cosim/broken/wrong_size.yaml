diagram: broken
blocks:
  src: {type: Constant, params: {value: [1.0, 2.0]}}
  plant: {type: StateSpace, params: {A: [[-1]], B: [[1]], C: [[1]]}}
connections:
  - [src.y, plant.u]
