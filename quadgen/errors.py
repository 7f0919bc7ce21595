"""Typed errors of the library. The CLI turns each into one line and exit code 2."""


class QuadgenError(Exception):
    """Base of every error a user can cause (bad input, missing tool, failing gate)."""


class ConfigError(QuadgenError):
    """A configuration/parameter file is wrong: names the key and what to do."""


class ToolchainError(QuadgenError):
    """A required external tool is missing or failed."""


class GateError(QuadgenError):
    """A law failed the flight gate (does not fly the seed scenario well enough)."""


class EmitError(QuadgenError):
    """Code generation refused its input (non-finite constant, bad identifier, ...)."""
