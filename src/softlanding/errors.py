"""Exceptions raised by softlanding.

Every error names the offending field (parameter, column, argument) and says what is allowed, so
that the CLI can print it as a single line without a traceback.
"""


class SoftlandingError(Exception):
    """Base class of all errors raised deliberately by softlanding."""


class ParameterError(SoftlandingError, ValueError):
    """An actuator parameter (or parameter file) is missing, non-finite, out of range or inconsistent."""


class SignalError(SoftlandingError, ValueError):
    """An input signal (table, CSV file, array, callable) is malformed."""


class SimulationError(SoftlandingError, RuntimeError):
    """A simulation could not meet its tolerance or its step budget."""
