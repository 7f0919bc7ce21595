"""Toolchains: the AVR and host compilers, the firmware build, the sketch's platform sources and MAVLink headers."""
