"""Output files are written whole or not at all: to a temporary file beside the target, then
renamed."""

from __future__ import annotations

import contextlib
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path

from omr_freq.errors import ParameterError

__all__ = ["atomic_path", "check_writable"]


def check_writable(
    path: str | Path, name: str = "out", suffixes: tuple[str, ...] | None = None
) -> Path:
    """Return ``path`` if a file can be created there, else raise :class:`ParameterError`.

    Parameters
    ----------
    path
        The file to be written.
    name
        The argument's name for the message.
    suffixes
        Allowed lower-case suffixes (for example ``(".png", ".svg", ".pdf")``), or any.
    """
    p = Path(path)
    if suffixes is not None and p.suffix.lower() not in suffixes:
        raise ParameterError(f"`{name}` must end in {', '.join(suffixes)}, got {str(p)!r}")
    parent = p.parent if str(p.parent) else Path(".")
    if p.is_dir():
        raise ParameterError(f"`{name}` must be a file path, got the directory {str(p)!r}")
    if not parent.is_dir():
        raise ParameterError(
            f"`{name}`: the directory {str(parent)!r} does not exist; "
            "create it or choose another path"
        )
    try:  # the real test of writability (os.access says yes to root everywhere)
        with tempfile.TemporaryFile(dir=parent):
            pass
    except OSError as exc:
        raise ParameterError(
            f"`{name}`: the directory {str(parent)!r} is not writable ({exc.strerror})"
        ) from None
    return p


@contextlib.contextmanager
def atomic_path(path: str | Path, name: str = "out") -> Iterator[Path]:
    """Yield a temporary path; on success it replaces ``path``, on error it is removed."""
    target = check_writable(path, name)
    fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=target.parent or ".")
    os.close(fd)
    tmp_path = Path(tmp)
    try:
        yield tmp_path
        # mkstemp creates 0600; give the file the permissions a plain open() would.
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp_path, 0o666 & ~umask)
        os.replace(tmp_path, target)
    finally:
        tmp_path.unlink(missing_ok=True)
