"""Errors of the traversability oracle."""

from __future__ import annotations

from zestnav.errors import ConfigError, ZestError

__all__ = [
    "OracleError",
    "OracleParseError",
    "OracleBackendError",
    "OracleNotConfiguredError",
    "ReplayMissError",
]


class OracleError(ZestError):
    """Base class of the oracle's errors."""


class OracleParseError(OracleError, ValueError):
    """A model's answer cannot be turned into traversability values (strict policy or no list)."""


class OracleBackendError(OracleError):
    """The backend failed after all retries (HTTP error, timeout, connection refused, bad reply).

    The message names the endpoint, the model and the last error; never the API key.
    """


class OracleNotConfiguredError(OracleError, ConfigError):
    """The OpenAI-compatible backend has neither an API key nor a base URL to talk to."""


class ReplayMissError(OracleError, LookupError):
    """Replay mode found no cached answer for a request (replay never calls the network)."""
