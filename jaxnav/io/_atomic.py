"""All-or-nothing file writes: a temporary file in the target's folder, then ``os.replace``."""

from __future__ import annotations

import contextlib
import os
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import IO

__all__ = ["atomic_write", "fsync_folder"]


def _default_mode() -> int:
    """The mode a plain ``open(path, "w")`` would give a new file (0o666 less the umask)."""
    mask = os.umask(0)
    os.umask(mask)
    return 0o666 & ~mask


_NEW_FILE_MODE = _default_mode()


def atomic_write(path: str | os.PathLike[str], content: str | bytes | Callable[[IO[str]], None]) -> Path:
    """Write a file so that it is either complete or not written at all.

    The text goes to a temporary file in the same folder as ``path`` (so that the final rename
    stays on one file system), is flushed to disk, and then replaces ``path`` with
    :func:`os.replace`, which is atomic on POSIX and Windows. If anything fails before that
    (an exception in ``content``, a full disk, Ctrl-C), the temporary file is removed and an
    existing ``path`` is left untouched. An existing file's permission bits are kept.

    Args:
        path: The file to write. Its folder must exist.
        content: The whole text, the whole content as ``bytes`` (written as they are), or a
            callback that writes the text to the open text stream it gets (UTF-8, ``"\\n"``
            line ends).

    Returns:
        ``path`` as a :class:`~pathlib.Path`.

    Raises:
        FileNotFoundError: If the folder of ``path`` does not exist.
        OSError: From the file system (a full disk, ...), naming ``path``.
    """
    path = Path(path)
    folder = path.parent
    if not folder.is_dir():
        raise FileNotFoundError(f"cannot write {path}: folder {folder} does not exist")
    mode = path.stat().st_mode & 0o7777 if path.exists() else _NEW_FILE_MODE
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=folder)
    try:
        binary = isinstance(content, bytes)
        with os.fdopen(fd, "wb") if binary else os.fdopen(fd, "w", encoding="utf-8", newline="\n") as stream:
            if callable(content):
                content(stream)
            else:
                stream.write(content)
            stream.flush()
            os.fsync(stream.fileno())
        os.chmod(tmp, mode)
        os.replace(tmp, path)
    except BaseException as exc:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        if isinstance(exc, OSError) and exc.filename is None and exc.errno is not None:
            # a failed write() names no file: say which one (a full disk, a quota)
            raise OSError(exc.errno, exc.strerror or str(exc), str(path)) from exc
        raise
    fsync_folder(folder)
    return path


def fsync_folder(folder: str | os.PathLike[str]) -> None:
    """Flush a folder's entries (renames, new and removed names) to disk, so that they survive
    a power cut as well as a killed process; a no-op where folders cannot be opened (Windows)."""
    try:
        fd = os.open(folder, os.O_RDONLY | getattr(os, "O_DIRECTORY", 0))
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass  # some file systems do not sync folders; the renames are still atomic
    finally:
        os.close(fd)
