diagram: broken
blocks:
  plant:
    type: StateSpace
    params: {B: [[1]], C: [[1]]}
