"""Exception hierarchy shared by every stage.

Every error that ZeST-Nav raises on bad input derives from :class:`ZestError`; the ones about
bad values also derive from :class:`ValueError`, so ``except ValueError`` keeps working for
callers that do not know this package.
"""

from __future__ import annotations

__all__ = [
    "ZestError",
    "InputError",
    "ConfigError",
    "MapFileError",
]


class ZestError(Exception):
    """Base class of all ZeST-Nav errors."""


class InputError(ZestError, ValueError):
    """An argument has the wrong shape, dtype, range or contains NaN/inf.

    The message names the argument and what is wrong with it.
    """


class ConfigError(ZestError, ValueError):
    """A configuration file or value is invalid; the message names the field."""


class MapFileError(ZestError, ValueError):
    """A saved map file is truncated, corrupted or of an incompatible version."""
