"""Errors of the log analyzer: defined in :mod:`quadpath.errors` (the one exception tree), named here too."""
from ..errors import (  # noqa: F401
    DecodeError,
    LimitExceeded,
    LogError,
    MappingError,
    NoSignalError,
    SchemaError,
    UnknownFormatError,
    UnreadableLogError,
)
