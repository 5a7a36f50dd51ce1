"""The twin's physical world: the acoustics (air, transducers, ray paths, echoes) and the ADC
frames it renders for the tag. Simulated on purpose: the only part of usloc that is not real."""
