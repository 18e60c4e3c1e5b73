"""The exception tree: everything quadpath raises on bad input derives from QuadpathError."""


class QuadpathError(Exception):
    """Base of quadpath's own errors."""


class PathFileError(QuadpathError, ValueError):
    """A path file that cannot be read or does not describe a valid path."""
