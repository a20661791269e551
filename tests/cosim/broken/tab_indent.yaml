diagram: tab_indent
blocks:
  src: {type: Constant}
	gain: {type: Gain}
connections: [[src.y, gain.u]]
