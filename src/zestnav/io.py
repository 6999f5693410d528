"""Small file helpers: atomic writes so that a crash never leaves a half-written file."""

from __future__ import annotations

import contextlib
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import IO, Any

import yaml

__all__ = ["atomic_write", "atomic_write_bytes", "atomic_write_text", "read_yaml"]


@contextlib.contextmanager
def atomic_write(path: str | os.PathLike[str], mode: str = "wb") -> Iterator[IO]:
    """Open a temporary file beside ``path``; on success rename it over ``path``.

    The rename is atomic on POSIX file systems, so readers see either the old file or the
    complete new one, never a partial write. On an exception the temporary file is removed
    and ``path`` is left untouched.

    Parameters
    ----------
    path : path-like
        Destination file. Its parent directory is created if missing.
    mode : {"wb", "w"}
        Binary or text mode.

    Yields
    ------
    file object
        The open temporary file.
    """
    if mode not in ("wb", "w"):
        raise ValueError(f"atomic_write mode must be 'wb' or 'w', got {mode!r}")
    dest = Path(path)
    dest.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp_name = tempfile.mkstemp(prefix=f".{dest.name}.", suffix=".tmp", dir=dest.parent)
    try:
        with os.fdopen(fd, mode, **({"encoding": "utf-8"} if mode == "w" else {})) as fh:
            yield fh
            fh.flush()
            os.fsync(fh.fileno())
        # mkstemp creates 0600 files; give the result the permissions a plain open() would
        # (0666 minus the umask), or keep those of the file being replaced.
        try:
            perms = os.stat(dest).st_mode & 0o7777
        except FileNotFoundError:
            perms = 0o666 & ~_current_umask()
        os.chmod(tmp_name, perms)
        os.replace(tmp_name, dest)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp_name)
        raise


def _current_umask() -> int:
    """The process umask, read without changing it where the OS allows (Linux /proc)."""
    try:
        with open("/proc/self/status", encoding="ascii") as fh:
            for line in fh:
                if line.startswith("Umask:"):
                    return int(line.split()[1], 8)
    except OSError:
        pass
    return 0o022


def atomic_write_bytes(path: str | os.PathLike[str], data: bytes) -> None:
    """Write ``data`` to ``path`` atomically (see :func:`atomic_write`)."""
    with atomic_write(path, "wb") as fh:
        fh.write(data)


def atomic_write_text(path: str | os.PathLike[str], text: str) -> None:
    """Write ``text`` (UTF-8) to ``path`` atomically (see :func:`atomic_write`)."""
    with atomic_write(path, "w") as fh:
        fh.write(text)


def read_yaml(path: str | os.PathLike[str], what: str, error: type[Exception], where: str | None = None) -> Any:
    """Parse a YAML file with ``yaml.safe_load`` (never executes tags).

    Parameters
    ----------
    path : path-like
        The file.
    what : str
        What the file is, for messages (``"config file"``, ``"world file"`` ...).
    error : exception type
        Raised, with a message naming the file, when it cannot be read or parsed.
    where : str, optional
        How messages name the file (default: ``str(path)``).

    Returns
    -------
    object
        The parsed document (``None`` for an empty file).

    Raises
    ------
    error
        ``"<where>: cannot read <what>: file not found"``, ``"<where>: cannot read <what> (...)"``
        or ``"<where>: not valid YAML (...)"``.
    """
    p = Path(path)
    name = str(p) if where is None else where
    try:
        text = p.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise error(f"{name}: cannot read {what}: file not found") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise error(f"{name}: cannot read {what} ({getattr(exc, 'strerror', None) or exc})") from None
    try:
        return yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise error(f"{name}: not valid YAML ({exc})") from None
