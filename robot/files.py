"""Files that are never lost: reads of regular files only, bounded; writes that replace the target
atomically; outputs that refuse to overwrite an input.

A write goes to a temporary file in the target's folder, is flushed to disk, and only then renamed
over the target (``os.replace``, what editors and pip do): a full disk, a crash or Ctrl-C leaves
the old file whole. Renaming replaces a symlink itself, never the file it points to.
"""

from __future__ import annotations

import contextlib
import os
import stat
import tempfile
from pathlib import Path

from .errors import UsageError

MAX_PATH_CHARS = 4096  # Linux's PATH_MAX; a longer path is bad usage, not an OS error


def check_path(path: str, what: str = "file") -> None:
    """Refuse an empty, too long or NUL-containing path as bad usage."""
    if not path or "\0" in path:
        raise UsageError(f"bad {what} path {path!r}")
    if len(path) > MAX_PATH_CHARS:
        raise UsageError(f"the {what} path is {len(path):,} characters long, more than {MAX_PATH_CHARS:,}")


def read_regular(path: str, limit_bytes: int, what: str = "file") -> bytes:
    """The bytes of ``path`` if it is a regular file of at most ``limit_bytes``; a FIFO, a device,
    a folder, a missing or unreadable file raise ``UsageError`` (exit 2) without blocking."""
    check_path(path, what)
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0))
    except FileNotFoundError:
        raise UsageError(f"{path}: no such file") from None
    except IsADirectoryError:
        raise UsageError(f"{path}: is a folder, not a {what}", help=f"give the path of a {what}") from None
    except OSError as exc:
        raise UsageError(f"{path}: cannot read: {exc.strerror}") from None
    try:
        _refuse_irregular(path, os.fstat(fd), limit_bytes, what)
    except UsageError:
        os.close(fd)
        raise
    with os.fdopen(fd, "rb") as f:
        try:
            data = f.read(limit_bytes + 1)
        except OSError as exc:
            raise UsageError(f"{path}: cannot read: {exc.strerror}") from None
    if len(data) > limit_bytes:
        raise UsageError(f"{path}: more than a {what} can be ({limit_bytes:,} bytes)")
    return data


def check_regular(path: str, limit_bytes: int, what: str = "file") -> None:
    """``UsageError`` unless ``path`` is a regular file of at most ``limit_bytes`` (for readers
    that open the file themselves, such as ``numpy.load``); nothing is opened, so nothing blocks."""
    check_path(path, what)
    try:
        st = os.stat(path)
    except FileNotFoundError:
        raise UsageError(f"{path}: no such file") from None
    except OSError as exc:
        raise UsageError(f"{path}: cannot read: {exc.strerror}") from None
    _refuse_irregular(path, st, limit_bytes, what)


def _refuse_irregular(path: str, st: os.stat_result, limit_bytes: int, what: str) -> None:
    if stat.S_ISDIR(st.st_mode):
        raise UsageError(f"{path}: is a folder, not a {what}", help=f"give the path of a {what}")
    if not stat.S_ISREG(st.st_mode):
        raise UsageError(f"{path}: not a regular file (a pipe or a device)", help=f"give the path of a {what}")
    if st.st_size > limit_bytes:
        raise UsageError(f"{path}: {st.st_size:,} bytes, more than a {what} can be ({limit_bytes:,})")


def same_file(a: str, b: str) -> bool:
    """Whether two paths name one file (the same inode: through symlinks and hard links too)."""
    try:
        return os.path.samefile(a, b)
    except OSError:
        return False


def check_output_place(path: str, what: str = "output") -> None:
    """``UsageError`` unless ``path`` can be written: its folder exists and takes files, and it is
    not itself a folder. Checked before the work whose result it holds (a run's log, a compiled
    timeline), so that work is not done only to be lost."""
    check_path(path, what)
    target = Path(path)
    folder = target.parent if str(target.parent) else Path(".")
    if target.is_dir():
        raise UsageError(f"{path}: is a folder, not a {what} file", help=f"give the path of the {what} file to write")
    if not folder.is_dir():
        raise UsageError(f"{path}: cannot write the {what}: no folder {folder}",
                         help="make the folder first, or write the file elsewhere")
    if not os.access(folder, os.W_OK | os.X_OK):
        raise UsageError(f"{path}: cannot write the {what}: the folder {folder} is not writable")


def refuse_overwriting(output: str, inputs, what: str = "output") -> None:
    """``UsageError`` if ``output`` cannot be written (``check_output_place``) or is one of
    ``inputs`` (by inode, so links count)."""
    check_output_place(output, what)
    for src in inputs:
        if src and same_file(output, src):
            raise UsageError(f"{output}: the {what} would overwrite its input {src}",
                             help=f"choose another {what} file")


@contextlib.contextmanager
def atomic_output(path: str, what: str = "output"):
    """Yield a temporary path in ``path``'s folder (with the same suffix); when the block ends
    without an error, the temporary file is flushed and renamed over ``path``. On any error it is
    removed and ``path`` is left as it was. An ``OSError`` becomes a ``UsageError``."""
    check_path(path, what)
    target = Path(path)
    folder = target.parent if str(target.parent) else Path(".")
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp" + target.suffix, dir=folder)
    except OSError as exc:
        raise UsageError(f"{path}: cannot write: {exc.strerror}") from None
    os.close(fd)
    try:
        yield tmp
        with open(tmp, "rb+") as f:
            os.fsync(f.fileno())
        try:
            mode = stat.S_IMODE(os.stat(path).st_mode)
        except OSError:
            mode = 0o666 & ~_umask()
        os.chmod(tmp, mode)
        os.replace(tmp, path)
    except OSError as exc:
        _remove(tmp)
        raise UsageError(f"{path}: cannot write: {exc.strerror or exc}", help="nothing was changed; free some "
                         "space or choose another place") from None
    except BaseException:
        _remove(tmp)
        raise


def write_text_atomic(path: str, text: str, what: str = "file") -> None:
    with atomic_output(path, what) as tmp:
        with open(tmp, "w", encoding="utf-8", newline="") as f:
            f.write(text)
            f.flush()


def rewrite_in_place(path: str, text: str, what: str = "program") -> None:
    """Rewrite the file a user edits (`arm fmt`, `arm check --fix`, `arm teach`) with ``text``,
    whole or not at all. Unlike an output, a symbolic link here is written through: the file it
    names is replaced and the link stays, as an editor's save does."""
    write_text_atomic(os.path.realpath(path) if os.path.islink(path) else path, text, what)


def _remove(path: str) -> None:
    try:
        os.unlink(path)
    except OSError:
        pass


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask
