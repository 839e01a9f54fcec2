"""Exceptions of psvs_sim. Every error a user can cause is one of these, with a message naming the problem."""


class PsvsSimError(Exception):
    """Base class of every error raised on purpose by psvs_sim."""


class InvalidInputError(PsvsSimError, ValueError):
    """An argument has the wrong shape, type, value or is not finite."""


class ConfigError(InvalidInputError):
    """A configuration describes something physically impossible or inconsistent."""


class ModelError(PsvsSimError):
    """A model file is missing, does not compile, or lacks a named element."""


class FileFormatError(PsvsSimError, ValueError):
    """A file users keep (path, calibration, result) is corrupt, of another schema version, or invalid."""


class UnreachableError(PsvsSimError):
    """A pose or a path cannot be reached by the arm."""


class ControllerError(PsvsSimError):
    """A controller under test failed on a step: it raised, or returned an action of the
    wrong shape or with a NaN/inf. ``reason`` names the kind for an episode's record:
    ``controller_raised``, ``controller_bad_shape`` or ``controller_nonfinite``."""

    def __init__(self, reason: str, message: str):
        super().__init__(message)
        self.reason = reason
