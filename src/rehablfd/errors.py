"""Errors a user can act on.

Every error that reaches a user is a :class:`RehabError` (or subclass) whose message names
the problem in one line: the file, the field, the frame numbers. The CLI prints that line and
exits 1; it never shows a traceback unless ``--debug`` is given.
"""


class RehabError(Exception):
    """A problem with the user's input, files, hardware or parameters, described in one line."""


class InputFileError(RehabError):
    """A file is missing, truncated, of an unknown version or holds nonsense."""


class ParameterError(RehabError, ValueError):
    """A parameter is out of range, not finite, or of the wrong shape."""


class MissingDependencyError(RehabError):
    """An optional backend is not installed; the message says how to install it."""


class HardwareError(RehabError):
    """A robot or camera could not be reached, stalled, or reported a fault."""
