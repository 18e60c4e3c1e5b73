"""Opening inputs and creating outputs safely.

- Inputs are opened only when they are regular files (a FIFO, device or socket is refused before it is
  opened for reading, so it can never hang the tool), without following a swap to a special file between
  the check and the open (the opened descriptor is checked again).
- Side files a log names (a bag folder's storage files) must stay inside that folder.
- Outputs are created exclusively (``O_CREAT | O_EXCL``, which never follows a symlink, dangling or
  not): an existing file is never overwritten, two writers never share one name.
"""
from __future__ import annotations

import errno
import os
import stat
from pathlib import Path

from ..errors import LimitExceeded, UnreadableLogError

_KINDS = ((stat.S_ISFIFO, "a FIFO (named pipe)"), (stat.S_ISCHR, "a character device"),
          (stat.S_ISBLK, "a block device"), (stat.S_ISSOCK, "a socket"), (stat.S_ISDIR, "a folder"))


def _kind(mode: int) -> str:
    for test, name in _KINDS:
        if test(mode):
            return name
    return "not a regular file"


def open_regular(path: str | os.PathLike, what: str = "input"):
    """A binary file object for reading ``path``, which must be a regular file; UnreadableLogError
    (naming the path and what it is) otherwise."""
    p = os.fspath(path)
    try:
        st = os.stat(p)
    except FileNotFoundError:
        raise UnreadableLogError(f"{p}: no such file") from None
    except OSError as e:
        raise UnreadableLogError(f"{p}: cannot read: {e.strerror or e}") from None
    if not stat.S_ISREG(st.st_mode):
        raise UnreadableLogError(f"{p}: {_kind(st.st_mode)}, not a regular file: refused as {what}")
    try:  # O_NONBLOCK: should the path have become a FIFO meanwhile, the open does not wait for a writer
        fd = os.open(p, os.O_RDONLY | os.O_NONBLOCK | os.O_NOCTTY | getattr(os, "O_CLOEXEC", 0))
    except OSError as e:
        raise UnreadableLogError(f"{p}: cannot read: {e.strerror or e}") from None
    st = os.fstat(fd)
    if not stat.S_ISREG(st.st_mode):
        os.close(fd)
        raise UnreadableLogError(f"{p}: {_kind(st.st_mode)}, not a regular file: refused as {what}")
    os.set_blocking(fd, True)
    return os.fdopen(fd, "rb")


def read_limited(path: str | os.PathLike, limit: int, what: str = "file", limit_name: str = "schema_bytes") -> bytes:
    """The whole content of a small regular file, refused (LimitExceeded) when over ``limit`` bytes."""
    with open_regular(path, what) as f:
        data = f.read(limit + 1)
    if len(data) > limit:
        raise LimitExceeded(limit_name, len(data), limit, f"{os.fspath(path)}: {what} is longer than")
    return data


def check_input(path: str | os.PathLike, what: str = "input") -> Path:
    """``path`` as a Path when it is a regular file or a folder; UnreadableLogError otherwise."""
    p = Path(path)
    try:
        st = p.stat()
    except FileNotFoundError:
        raise UnreadableLogError(f"{p}: no such file") from None
    except OSError as e:
        raise UnreadableLogError(f"{p}: cannot read: {e.strerror or e}") from None
    if not (stat.S_ISREG(st.st_mode) or stat.S_ISDIR(st.st_mode)):
        raise UnreadableLogError(f"{p}: {_kind(st.st_mode)}, not a regular file: refused as {what}")
    return p


def confined(folder: Path, member: str) -> Path | None:
    """``folder / member`` when it names a regular file inside ``folder`` (after resolving symlinks and
    ``..``), else None."""
    if not isinstance(member, str) or not member or "\x00" in member or os.path.isabs(member):
        return None
    base = folder.resolve()
    target = (base / member).resolve()
    if target.parent != base and base not in target.parents:
        return None
    try:
        if not stat.S_ISREG(target.stat().st_mode):
            return None
    except OSError:
        return None
    return folder / member


def _what_is_there(path: str) -> str:
    """What holds ``path`` already, for the message of a refused output."""
    try:
        st = os.lstat(path)
    except OSError:
        return "something"
    if stat.S_ISLNK(st.st_mode):
        try:
            return f"a symlink (to {os.readlink(path)!r}, left untouched)"
        except OSError:
            return "a symlink"
    return "a file" if stat.S_ISREG(st.st_mode) else _kind(st.st_mode)


def _exists(path: str) -> FileExistsError:
    e = FileExistsError(f"{path}: {_what_is_there(path)} is there already: refused as an output, never "
                        "overwritten")
    e.errno = errno.EEXIST  # str(e) stays the message
    return e


def create_exclusive(path: str | os.PathLike, mode: int = 0o644):
    """A new file opened for binary writing; FileExistsError (naming the path and what is there) when anything
    (a file, a symlink, even a dangling one) is already there: nothing is ever written over or through."""
    p = os.fspath(path)
    flags = os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_NOFOLLOW", 0) | getattr(os, "O_CLOEXEC", 0)
    try:
        fd = os.open(p, flags, mode)
    except FileExistsError:
        raise _exists(p) from None
    return os.fdopen(fd, "wb")


def replace_exclusive(path: str | os.PathLike, mode: int = 0o644):
    """A new file opened for binary writing that replaces ``path`` (the ``--force`` of an output): whatever name
    is there (a file or a symlink) is removed and a new file created exclusively, so a symlink is replaced itself
    and its target never written. A folder is refused (IsADirectoryError)."""
    p = os.fspath(path)
    try:
        if stat.S_ISDIR(os.lstat(p).st_mode):
            raise IsADirectoryError(f"{p}: a folder: refused as an output")
        os.unlink(p)
    except FileNotFoundError:
        pass
    return create_exclusive(p, mode)


def check_new_output(path: str | os.PathLike) -> None:
    """FileExistsError (the message of create_exclusive) when ``path`` is taken already: the check made before a
    long run, so that it fails at once rather than at the end. The file is still created with create_exclusive."""
    p = os.fspath(path)
    if os.path.lexists(p):
        raise _exists(p)


def create_unique(folder: str | os.PathLike, stem: str, suffix: str, tries: int = 10_000):
    """(path, file) of a new file ``folder/stem+suffix``, or ``stem_1+suffix``, ... (the first name
    nothing holds), created exclusively: safe when several processes write into one folder."""
    for k in range(tries):
        name = os.path.join(os.fspath(folder), f"{stem}{'' if k == 0 else f'_{k}'}{suffix}")
        try:
            return name, create_exclusive(name)
        except FileExistsError:
            continue
    raise FileExistsError(f"{folder}: {tries} files named {stem}*{suffix} exist already")
