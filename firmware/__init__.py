"""The MEGA firmware's C, shipped as package data (no Python here: the build helpers are quadgen.codegen.build)."""
