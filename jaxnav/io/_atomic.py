"""All-or-nothing file writes: a temporary file in the target's folder, then ``os.replace``."""

from __future__ import annotations

import contextlib
import os
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import IO

__all__ = ["atomic_write"]


def _default_mode() -> int:
    """The mode a plain ``open(path, "w")`` would give a new file (0o666 less the umask)."""
    mask = os.umask(0)
    os.umask(mask)
    return 0o666 & ~mask


_NEW_FILE_MODE = _default_mode()


def atomic_write(
    path: str | os.PathLike[str], content: str | bytes | Callable[[IO[str]], None]
) -> Path:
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
    """
    path = Path(path)
    folder = path.parent
    if not folder.is_dir():
        raise FileNotFoundError(f"cannot write {path}: folder {folder} does not exist")
    mode = path.stat().st_mode & 0o7777 if path.exists() else _NEW_FILE_MODE
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=folder)
    try:
        binary = isinstance(content, bytes)
        with (os.fdopen(fd, "wb") if binary else
              os.fdopen(fd, "w", encoding="utf-8", newline="\n")) as stream:
            if callable(content):
                content(stream)
            else:
                stream.write(content)
            stream.flush()
            os.fsync(stream.fileno())
        os.chmod(tmp, mode)
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise
    return path
