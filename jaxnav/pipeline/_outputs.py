"""Paths checked before any computing, and output sets that survive interruption.

:func:`check_output_folder` refuses an output folder that is a file, lies under a file, is a
dangling or looping symbolic link or cannot be written; :func:`check_inputs_outside` refuses an
input file that the output set would replace. Both run before the filter does.

:class:`OutputFolder` holds one run's output folder: it takes an advisory lock (``flock`` on
``.jaxnav.lock`` in the folder), so that a second run into the same folder is refused before it
computes; it finishes or undoes a write that an earlier, interrupted run left behind; and
:meth:`OutputFolder.write` swaps the new output set in, all or nothing:

1. every file is written into a staging folder ``.jaxnav-new-*`` inside the output folder;
2. a journal ``.jaxnav-journal.json`` (written and flushed to disk before any rename) lists the
   staging folder, the new names and the earlier run's files (of :data:`OUTPUT_NAMES`);
3. the earlier files are renamed into ``.jaxnav-new-*/.old``, then the new ones into the folder;
4. the journal is marked committed, then the staging folder and the journal are removed.

Each rename is atomic, and the journal says which set every file belongs to, so a run killed at
any instant (SIGKILL, a power cut) is rolled back by the next run into the folder (earlier set
restored) when the journal is not committed, and its cleanup finished when it is. SIGINT and
SIGTERM are held back during steps 2-4 (a few renames): one that arrives there rolls the swap back
before it takes effect. Files of an earlier run that this run does not produce are removed (the
new ``summary.json`` lists the set in ``outputs``).
"""

from __future__ import annotations

import contextlib
import errno
import json
import os
import shutil
import signal
import sys
import tempfile
from collections.abc import Callable, Iterable
from pathlib import Path

from ..io._atomic import atomic_write, fsync_folder

try:
    import fcntl
except ImportError:  # Windows: no advisory lock (docs/guide/faults-outputs.md)
    fcntl = None

__all__ = [
    "OUTPUT_NAMES",
    "LOCK_NAME",
    "JOURNAL_NAME",
    "STAGE_PREFIX",
    "OutputFolder",
    "check_output_folder",
    "check_input_file",
    "check_inputs_outside",
    "recover_output_folder",
    "write_output_set",
]

#: Every file ``jaxnav run`` may write into ``outputpath``.
OUTPUT_NAMES = (
    "navresult.nav",
    "imuerror.txt",
    "std.txt",
    "summary.json",
    "trajectory.png",
    "errors.png",
    "smoothed.nav",
    "smoothed_std.txt",
    "smoothed_imuerror.txt",
)
#: The lock file, the journal and the staging folders' prefix, inside the output folder.
LOCK_NAME = ".jaxnav.lock"
JOURNAL_NAME = ".jaxnav-journal.json"
STAGE_PREFIX = ".jaxnav-new-"
_OLD = ".old"
_HELD = {signal.SIGINT, signal.SIGTERM} | ({signal.SIGHUP} if hasattr(signal, "SIGHUP") else set())

#: Tests only: called as ``hook(step, what)`` at every step boundary of a write and of a
#: recovery (the interruption points of tests/test_outputs_interrupt.py).
_step_hook: Callable[[int, str], None] | None = None


class _Steps:
    def __init__(self):
        self.n = 0

    def __call__(self, what: str) -> None:
        self.n += 1
        if _step_hook is not None:
            _step_hook(self.n, what)


def check_input_file(path: str | os.PathLike[str], what: str) -> Path:
    """``path`` is an existing, readable file; else ValueError naming ``what`` and the path."""
    p = Path(path)
    if not p.exists():
        raise ValueError(f"{what} {p} does not exist" + _link_note(p))
    if p.is_dir():
        raise ValueError(f"{what} {p} is a folder, not a file")
    if not os.access(p, os.R_OK):
        raise ValueError(f"{what} {p} is not readable")
    return p


def _link_note(p: Path) -> str:
    """``": it is a symbolic link to ..., which does not exist"`` (or loops) for a broken
    link, else ``""``."""
    if not os.path.islink(p):
        return ""
    try:
        os.stat(p)
    except OSError as exc:
        if exc.errno == errno.ELOOP:
            return ": it is a symbolic link that loops (it leads back to itself)"
        return f": it is a symbolic link to {os.readlink(p)}, which does not exist"
    return ""


def check_output_folder(folder: str | os.PathLike[str]) -> Path:
    """The output folder can hold a new output set: it is (or can be made) a writable folder,
    no part of its path is a broken symbolic link, and none of :data:`OUTPUT_NAMES` in it is a
    folder or read-only. Nothing is created.

    Raises:
        ValueError: naming the folder and what is wrong.
    """
    folder = Path(folder)
    if folder.exists() and not folder.is_dir():
        raise ValueError(f"outputpath {folder} is a file, not a folder")
    base = folder
    while not base.exists():
        if os.path.lexists(base):  # a name that exists, but does not lead anywhere
            where = f"outputpath {folder}" + ("" if base == folder else f": {base}")
            raise ValueError(f"{where}{_link_note(base) or ' cannot be reached'} (nothing was computed)")
        if base.parent == base:
            break
        base = base.parent
    if not base.is_dir():
        raise ValueError(f"outputpath {folder}: {base} is a file, so the folder cannot be made")
    if not os.access(base, os.W_OK | os.X_OK):
        raise ValueError(f"outputpath {folder}: {base} is not writable")
    for name in OUTPUT_NAMES:
        target = folder / name
        if target.is_dir():
            raise ValueError(
                f"outputpath {folder}: {name} is a folder; it cannot be replaced by the output file"
            )
        if target.exists() and not (target.stat().st_mode & 0o222 and os.access(target, os.W_OK)):
            # Read-only: the user protected it (also honoured when running as root).
            raise ValueError(
                f"outputpath {folder}: {name} is read-only; make it writable or "
                "remove it (nothing was written)"
            )
    for name in (LOCK_NAME, JOURNAL_NAME):
        if (folder / name).is_dir():
            raise ValueError(
                f"outputpath {folder}: {name} is a folder; jaxnav needs that name for a file of its own"
            )
    return folder


def check_inputs_outside(
    folder: str | os.PathLike[str], inputs: Iterable[tuple[str, str | os.PathLike[str] | None]]
) -> None:
    """No input file is one of the files the output set in ``folder`` replaces (symbolic links
    followed): comparing against ``OUTPUTPATH/navresult.nav`` would overwrite the reference.

    Args:
        inputs: ``(what, path)`` pairs, e.g. ``("--truth", path)``; a ``None`` path is skipped.

    Raises:
        ValueError: naming the input, the output file and what to do.
    """
    targets = {os.path.realpath(Path(folder) / n): n for n in OUTPUT_NAMES + (LOCK_NAME, JOURNAL_NAME)}
    for what, path in inputs:
        if path is None:
            continue
        name = targets.get(os.path.realpath(path))
        if name is not None:
            target = Path(folder) / name
            same = os.path.abspath(path) == os.path.abspath(target)
            raise ValueError(
                f"{what} {path}" + ("" if same else f" (that is {target})") + " is a file of the "
                "output set this run replaces: copy it out of the output folder first, or choose "
                "another outputpath (nothing was computed)"
            )


def _size(path: Path) -> int:
    total = 0
    for root, _, files in os.walk(path):
        for f in files:
            with contextlib.suppress(OSError):
                total += os.lstat(os.path.join(root, f)).st_size
    return total


def _remove(path: Path) -> None:
    with contextlib.suppress(FileNotFoundError):
        os.remove(path)


def _read_journal(folder: Path) -> dict | None:
    try:
        text = (folder / JOURNAL_NAME).read_text(encoding="utf-8")
    except FileNotFoundError:
        return None
    try:
        journal = json.loads(text)
        ok = (
            isinstance(journal, dict)
            and journal.get("state") in ("swap", "commit")
            and isinstance(journal.get("stage"), str)
            and journal["stage"].startswith(STAGE_PREFIX)
            and "/" not in journal["stage"]
            and all(
                isinstance(journal.get(k), list) and set(journal[k]) <= set(OUTPUT_NAMES)
                for k in ("new", "old")
            )
        )
    except ValueError:
        ok = False
    if not ok:
        raise ValueError(
            f"outputpath {folder}: {folder / JOURNAL_NAME} is not a journal jaxnav "
            "wrote; look at the folder's files and remove it (nothing was computed)"
        )
    return journal


def _roll_back(folder: Path, journal: dict, steps: _Steps) -> None:
    """Undo a swap that was not committed; each step may be repeated (a second interruption)."""
    stage = folder / journal["stage"]
    old = stage / _OLD
    for name in journal["new"]:
        # placed already: its staged copy is gone, and the earlier file (if any) was moved aside
        placed = not os.path.lexists(stage / name) and (
            name not in journal["old"] or os.path.lexists(old / name)
        )
        if placed and os.path.lexists(folder / name):
            os.remove(folder / name)
            steps(f"removed new {name}")
    for name in journal["old"]:
        if os.path.lexists(old / name):
            os.replace(old / name, folder / name)
            steps(f"restored {name}")
    fsync_folder(folder)


def _finish(folder: Path, journal: dict | None, steps: _Steps) -> None:
    if journal is not None:
        shutil.rmtree(folder / journal["stage"], ignore_errors=True)
        steps("removed the staging folder")
    _remove(folder / JOURNAL_NAME)
    fsync_folder(folder)
    steps("removed the journal")


def _roll_back_legacy(folder: Path, stage: Path) -> list[str]:
    """A staging folder without a journal whose ``.old`` holds files: a swap of a jaxnav
    without journal, killed half way (it moved every earlier file aside first, then placed the
    new ones in order, ``navresult.nav`` first). Puts the earlier files back; returns their names."""
    old = stage / _OLD
    names = [n for n in OUTPUT_NAMES if os.path.lexists(old / n)]
    if not names:
        return []
    if not os.path.lexists(stage / "navresult.nav"):  # placing had begun: the folder's are new
        for n in OUTPUT_NAMES:
            if not os.path.lexists(old / n) or os.path.lexists(folder / n):
                _remove(folder / n)
    for n in names:
        os.replace(old / n, folder / n)
    fsync_folder(folder)
    return names


def recover_output_folder(folder: str | os.PathLike[str], steps: _Steps | None = None) -> list[str]:
    """Finish or undo what an interrupted run left in ``folder``: a journal's swap is rolled
    back (not committed: the earlier set is restored) or its cleanup finished (committed), and
    staging folders and temporary files of interrupted runs are removed. Call it while holding
    the folder's lock (:class:`OutputFolder` does). Returns one line per thing done.
    """
    folder = Path(folder)
    steps = steps or _Steps()
    notes = []
    journal = _read_journal(folder)
    if journal is not None:
        if journal["state"] == "swap":
            _roll_back(folder, journal, steps)
            notes.append(
                f"{folder}: undid the output swap of an interrupted run (journal "
                f"{JOURNAL_NAME}): the earlier outputs ({', '.join(journal['old']) or 'none'}) "
                "are back, its unfinished new set was removed"
            )
        else:
            notes.append(
                f"{folder}: finished the cleanup of an interrupted run whose new outputs "
                f"({', '.join(journal['new'])}) were complete (journal {JOURNAL_NAME})"
            )
        _finish(folder, journal, steps)
    for entry in sorted(folder.iterdir()):
        name = entry.name
        if name.startswith(STAGE_PREFIX) and entry.is_dir() and not entry.is_symlink():
            size = _size(entry)
            restored = _roll_back_legacy(folder, entry)
            shutil.rmtree(entry, ignore_errors=True)
            notes.append(
                f"removed the staging folder {entry} ({size / 1e6:.1f} MB) of an interrupted "
                "run"
                + (
                    f"; put back the earlier {', '.join(restored)} it held"
                    if restored
                    else "; the outputs were not affected"
                )
            )
        elif name.startswith(f".{JOURNAL_NAME}.") and name.endswith(".tmp"):
            _remove(entry)
    return notes


class _HoldSignals:
    """Hold back SIGINT, SIGTERM and SIGHUP in this thread (they stay pending, then act on
    exit); :meth:`pending` says whether one arrived meanwhile. A no-op without
    ``pthread_sigmask`` (Windows)."""

    def __enter__(self):
        self.on = hasattr(signal, "pthread_sigmask")
        if self.on:
            self.before = signal.pthread_sigmask(signal.SIG_BLOCK, _HELD)
        return self

    def pending(self) -> bool:
        return self.on and bool(signal.sigpending() & _HELD)

    def __exit__(self, *exc):
        if self.on:
            signal.pthread_sigmask(signal.SIG_SETMASK, self.before)


class Interrupted(KeyboardInterrupt):
    """A signal held back during the swap arrived before it was committed: the swap was rolled
    back. Raised only where the signal's own action does not act (no Python handler)."""


def _describe(exc: OSError, what: Path, folder: Path) -> OSError:
    """``exc`` (from a writer or a rename) as an OSError naming ``what``."""
    text = f"{exc.strerror or exc} (the output set was not written; {folder} is unchanged)"
    return OSError(exc.errno, text, str(what))


class OutputFolder:
    """One run's output folder, held from before the computing until the outputs are written
    (module docstring): ``with OutputFolder(path) as out: ...; out.write(writers)``.

    Entering checks the folder (:func:`check_output_folder`), makes it if it is missing, takes
    its lock and recovers what an interrupted run left (:func:`recover_output_folder`;
    :attr:`notes` says what, and each line is printed on stderr). Leaving releases the lock,
    and removes the folders it made if the run failed before writing.

    Raises:
        ValueError: if the folder is unusable or another run holds it (naming it and the
            other process).
        OSError: if the folder cannot be made or the lock file written (a full disk), naming
            the path.
    """

    def __init__(self, folder: str | os.PathLike[str]):
        self.folder = Path(folder)
        self.notes: list[str] = []
        self.committed = False
        self._made: list[Path] = []
        self._fd: int | None = None

    def __enter__(self) -> OutputFolder:
        folder = check_output_folder(self.folder)
        missing = []
        p = folder
        while not p.exists():
            missing.append(p)
            p = p.parent
        try:
            for p in reversed(missing):
                p.mkdir()
                self._made.append(p)
            self._lock()
            self.notes = recover_output_folder(folder)
        except BaseException:
            self._release(failed=True)
            raise
        for note in self.notes:
            print(f"jaxnav: {note}", file=sys.stderr)
        return self

    def __exit__(self, kind, exc, tb) -> None:
        if exc is not None and isinstance(exc, KeyboardInterrupt):
            exc.jaxnav_output = (self.folder, self.committed)  # for the CLI's one line
        self._release(failed=not self.committed)

    def _lock(self) -> None:
        path = self.folder / LOCK_NAME
        while True:
            try:
                fd = os.open(path, os.O_RDWR | os.O_CREAT | getattr(os, "O_CLOEXEC", 0), 0o644)
            except OSError as exc:
                raise _describe_lock(exc, path) from exc
            if fcntl is None:
                break
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError as exc:
                try:
                    holder = os.read(fd, 64).decode("ascii", "replace").strip()
                finally:
                    os.close(fd)
                if exc.errno in (errno.EAGAIN, errno.EACCES, errno.EWOULDBLOCK):
                    who = f" (process {holder})" if holder.isdigit() else ""
                    raise ValueError(
                        f"outputpath {self.folder} is in use by another jaxnav run{who}: its lock "
                        f"{path} is held. Wait for that run to finish, or choose another "
                        "outputpath (nothing was computed)"
                    ) from None
                raise _describe_lock(exc, path) from exc
            try:  # the file may have been removed by the run that held it: lock the new one
                same = os.path.samestat(os.fstat(fd), os.stat(path))
            except FileNotFoundError:
                same = False
            if same:
                break
            os.close(fd)
        self._fd = fd
        try:
            os.ftruncate(fd, 0)
            os.write(fd, f"{os.getpid()}\n".encode())
            os.fsync(fd)
        except OSError as exc:  # a full disk shows here, before any computing
            self._release(failed=True)
            raise _describe_lock(exc, path) from exc

    def _release(self, failed: bool) -> None:
        if self._fd is not None:
            _remove(self.folder / LOCK_NAME)  # while still locked: see _lock
            os.close(self._fd)
            self._fd = None
        if failed:
            for p in reversed(self._made):  # a failed run leaves no new empty folder
                with contextlib.suppress(OSError):
                    p.rmdir()
        self._made = []

    def write(self, writers: dict[str, Callable[[Path], object]]) -> list[str]:
        """Write the files ``writers`` (name -> ``write(path)``) into the folder, all or nothing
        (module docstring). Returns the names written.

        Raises:
            OSError or ValueError: from a writer or a rename, naming the file; the folder then
                holds the earlier set.
            KeyboardInterrupt: on SIGINT; the folder then holds the earlier set unless
                :attr:`committed`.
        """
        unknown = set(writers) - set(OUTPUT_NAMES)
        if unknown:
            raise ValueError(f"not output names: {sorted(unknown)}")
        if self._fd is None and fcntl is not None:
            raise RuntimeError("OutputFolder.write outside its `with` block")
        folder, steps = self.folder, _Steps()
        stage = Path(tempfile.mkdtemp(prefix=STAGE_PREFIX, dir=folder))
        try:
            steps("made the staging folder")
            for name, write in writers.items():
                try:
                    write(stage / name)
                except OSError as exc:
                    raise _describe(exc, folder / name, folder) from exc
                steps(f"staged {name}")
            (stage / _OLD).mkdir()
            fsync_folder(stage)
            with _HoldSignals() as held:
                self._swap(stage, list(writers), held, steps)
            if not self.committed:  # a held signal whose handler did not raise: still not written
                raise Interrupted(f"interrupted: the output set was not written; {folder} is unchanged")
        finally:
            if not os.path.lexists(folder / JOURNAL_NAME):  # else the next run recovers it
                shutil.rmtree(stage, ignore_errors=True)
        return list(writers)

    def _swap(self, stage: Path, new: list[str], held: _HoldSignals, steps: _Steps) -> None:
        folder = self.folder
        old = [n for n in OUTPUT_NAMES if os.path.lexists(folder / n)]
        journal = dict(state="swap", stage=stage.name, new=new, old=old, pid=os.getpid())
        try:
            atomic_write(folder / JOURNAL_NAME, json.dumps(journal) + "\n")
        except OSError as exc:
            raise _describe(exc, folder / JOURNAL_NAME, folder) from exc
        try:
            steps("wrote the journal")
            for name in old:
                os.replace(folder / name, stage / _OLD / name)
                steps(f"moved earlier {name} aside")
            for name in new:
                os.replace(stage / name, folder / name)
                steps(f"placed {name}")
            if held.pending():  # SIGINT/SIGTERM meanwhile: it was not asked to finish
                raise Interrupted("interrupted during the output swap")
            fsync_folder(stage / _OLD)  # the renames reach the disk before the commit does
            fsync_folder(folder)
            atomic_write(folder / JOURNAL_NAME, json.dumps(dict(journal, state="commit")) + "\n")
        except BaseException as exc:
            try:
                _roll_back(folder, journal, steps)
                _finish(folder, journal, steps)
            except BaseException:
                pass  # the journal stays: the next run into the folder rolls back
            if isinstance(exc, Interrupted):
                return  # the held signal acts when the signals are released (its own action)
            if isinstance(exc, OSError) and not isinstance(exc.filename, str):
                raise _describe(exc, folder, folder) from exc
            raise
        self.committed = True
        steps("committed")
        _finish(folder, journal, steps)


def _describe_lock(exc: OSError, path: Path) -> OSError:
    return OSError(
        exc.errno,
        f"{exc.strerror or exc} (the lock file of the output folder; nothing was computed)",
        str(path),
    )


def write_output_set(
    folder: str | os.PathLike[str], writers: dict[str, Callable[[Path], object]]
) -> list[str]:
    """Write the files ``writers`` (name -> ``write(path)``) into ``folder``, all or nothing,
    under its lock (:class:`OutputFolder`). Returns the names written.

    Raises:
        OSError or ValueError: from a writer or a move; the folder then holds the earlier set.
    """
    with OutputFolder(folder) as out:
        return out.write(writers)
