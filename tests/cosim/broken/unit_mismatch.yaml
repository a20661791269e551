diagram: broken
blocks:
  push: {type: "tests.cosim.plugin_blocks:ForceSource"}
  probe: {type: "tests.cosim.plugin_blocks:PositionProbe"}
connections:
  - [push.f, probe.x]
