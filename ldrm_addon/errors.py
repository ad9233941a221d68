"""Exceptions the engine raises. Each message says what to change, so a Blender operator can show it as it is."""


class LdrmError(Exception):
    """Base class of every error the engine raises on purpose."""


class ParameterError(LdrmError, ValueError):
    """A parameter is out of range, not finite or inconsistent with another one."""


class BakeIOError(LdrmError, OSError):
    """A file or folder could not be read or written."""


class CancelledError(LdrmError):
    """The caller asked the bake to stop; the previous good bake is still in place."""
