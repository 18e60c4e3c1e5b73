"""Errors of the log analyzer; all derive from :class:`quadpath.errors.QuadpathError`."""
from ..errors import QuadpathError


class LogError(QuadpathError):
    """A log that cannot be analyzed."""


class UnknownFormatError(LogError, ValueError):
    """A file whose content is none of the supported log formats."""


class UnreadableLogError(LogError, OSError):
    """A file of a known format that cannot be opened at all (missing, empty, corrupt header)."""


class NoSignalError(LogError):
    """A log that was read but holds no signal the analyzer can use."""


class MappingError(LogError, ValueError):
    """A bad signal mapping (command line or config file)."""


class DecodeError(LogError):
    """A channel whose messages cannot be decoded."""
