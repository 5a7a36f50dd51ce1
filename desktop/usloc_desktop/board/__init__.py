"""The tag board seen from the host: the virtual board (MicroPython unix port on a pseudo-terminal)
and the world server behind its radio and ADC, deploying with mpremote, reading its records."""
