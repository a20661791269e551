diagram: missing_fmu
# the FMU beside this file is VanDerPol.fmu (an empty stand-in: the path is checked first)
blocks:
  oscillator:
    type: fmu
    path: VanDerPoll.fmu
