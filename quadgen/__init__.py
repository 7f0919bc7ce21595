"""quadgen: nonlinear quadcopter control, from CasADi equations to an Arduino MEGA 2560."""

__version__ = "0.1.0"
