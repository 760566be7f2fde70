"""Files in and out: inputs must be regular files, outputs are checked before any work and
written atomically (a reader never sees half a file, and nothing is overwritten by accident).

Every refusal is an :class:`~tcover.errors.InputError` naming the path and saying what it is
(``is a folder``, ``is a FIFO, not a regular file``, ``is a symlink loop``), so the CLI can say it
on one line before it builds anything.
"""

from __future__ import annotations

import errno
import os
import stat
import tempfile
from pathlib import Path

from tcover.errors import InputError

#: What a non-regular file is, by its ``stat`` type, for messages.
_KINDS = ((stat.S_ISFIFO, "a FIFO"), (stat.S_ISCHR, "a character device"),
          (stat.S_ISBLK, "a block device"), (stat.S_ISSOCK, "a socket"))


def describe_non_regular(mode: int) -> str | None:
    """Why a file of this ``st_mode`` cannot be read as data, or ``None`` for a regular file."""
    if stat.S_ISREG(mode):
        return None
    if stat.S_ISDIR(mode):
        return "is a folder, not a file"
    kind = next((name for test, name in _KINDS if test(mode)), "a special file")
    return f"is {kind}, not a regular file"


def _stat_error(path: Path, exc: OSError) -> str:
    """The reason ``os.stat`` failed, in words (a dangling link or a loop says so)."""
    if exc.errno == errno.ELOOP:
        return "is a symlink loop"
    if exc.errno == errno.ENOENT:
        return "is a symlink to a missing file" if path.is_symlink() else "no such file"
    if exc.errno == errno.ENOTDIR:
        return "no such file (a folder on its path is a file)"
    return f"cannot be read ({exc.strerror})"


def input_problem(path: str | os.PathLike) -> str | None:
    """Why ``path`` cannot be read as an input file, or ``None`` when it is a regular file.

    Only ``os.stat`` is used, so a FIFO is never opened (opening one blocks until a writer
    comes).
    """
    path = Path(path)
    try:
        mode = os.stat(path).st_mode
    except OSError as exc:
        return _stat_error(path, exc)
    return describe_non_regular(mode)


def check_input_file(path: str | os.PathLike, where: str | None = None) -> Path:
    """Refuse an input that is missing, a folder, a FIFO, a device or a symlink loop.

    Parameters
    ----------
    path
        The file to read.
    where
        What the message names (the key the path came from); the path itself by default.

    Returns
    -------
    pathlib.Path
        ``path``.

    Raises
    ------
    InputError
        Naming ``where`` (and the path) and what the path is.
    """
    path = Path(path)
    problem = input_problem(path)
    if problem is not None:
        raise InputError(str(path) if where is None else f"{where}: {str(path)!r}", problem)
    return path


def read_regular_bytes(path: str | os.PathLike) -> bytes:
    """The bytes of a regular file; anything else is refused without blocking.

    The file is opened non-blocking and checked with ``fstat`` on the open descriptor, so a
    FIFO swapped in after a check is refused too, never waited on.
    """
    path = Path(path)
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK)
    except OSError as exc:
        raise InputError(str(path), _stat_error(path, exc)) from None
    problem = describe_non_regular(os.fstat(fd).st_mode)
    if problem is not None:
        os.close(fd)
        raise InputError(str(path), problem)
    with os.fdopen(fd, "rb") as handle:
        try:
            return handle.read()
        except OSError as exc:
            raise InputError(str(path), f"cannot be read ({exc.strerror})") from None


def _writable_folder_problem(folder: Path) -> str | None:
    """Why files cannot be created in ``folder``, or ``None``."""
    if not folder.exists():
        return f"folder {str(folder)!r} does not exist"
    if not folder.is_dir():
        return f"{str(folder)!r} is not a folder"
    if not os.access(folder, os.W_OK | os.X_OK):
        return f"folder {str(folder)!r} is not writable"
    return None


def check_output_file(path: str | os.PathLike, overwrite: bool = False) -> Path:
    """Refuse, before any work, an output file that could not be written.

    Parameters
    ----------
    path
        The file to write.
    overwrite
        Whether an existing regular file may be replaced.

    Returns
    -------
    pathlib.Path
        ``path``.

    Raises
    ------
    InputError
        Naming ``path``: it is a folder or another non-regular file, it exists (without
        ``overwrite``), or its folder is missing, not a folder or not writable.
    """
    path = Path(path)
    if path.exists() or path.is_symlink():
        problem = input_problem(path)
        if problem == "is a folder, not a file":
            raise InputError(str(path), "is a folder; give a file name")
        if problem is not None and "symlink" not in problem:
            raise InputError(str(path), problem)
        if not overwrite:
            raise InputError(str(path), "already exists (pass --overwrite to replace it)")
    problem = _writable_folder_problem(path.parent)
    if problem is not None:
        raise InputError(str(path), problem)
    return path


def check_output_folder(path: str | os.PathLike) -> Path:
    """Refuse, before any work, an output folder that could not be made or written.

    A missing folder is fine when it can be created: its nearest existing ancestor must be a
    writable folder.

    Raises
    ------
    InputError
        Naming ``path``: it (or an ancestor) is a file, or the folder is not writable.
    """
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise InputError(str(path), "is a file; give a folder")
    ancestor = path
    while not ancestor.exists() and ancestor != ancestor.parent:
        if ancestor.is_symlink():
            raise InputError(str(path), f"{str(ancestor)!r} is a broken symlink")
        ancestor = ancestor.parent
    problem = _writable_folder_problem(ancestor)
    if problem is not None:
        raise InputError(str(path), problem)
    return path


def write_bytes_atomic(path: str | os.PathLike, data: bytes, *, overwrite: bool = False) -> None:
    """Write ``data`` to ``path`` through a temporary file in the same folder and a rename.

    Raises
    ------
    InputError
        If ``path`` exists and ``overwrite`` is false, is a folder, or its folder does not
        exist or is not writable (:func:`check_output_file`), or the write fails.
    """
    path = check_output_file(path, overwrite)
    # mkstemp makes a private (0600) file; give the result the usual permissions instead, or
    # keep those of the file it replaces.
    mode = path.stat().st_mode & 0o7777 if path.exists() else 0o666 & ~_umask()
    try:
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    except OSError as exc:
        raise InputError(str(path), f"cannot be written ({exc.strerror})") from None
    try:
        os.fchmod(fd, mode)
        with os.fdopen(fd, "wb") as handle:
            handle.write(data)
            handle.flush()
            os.fsync(handle.fileno())
        os.replace(tmp, path)
    except BaseException as exc:
        if os.path.exists(tmp):
            os.unlink(tmp)
        if isinstance(exc, OSError):
            raise InputError(str(path), f"cannot be written ({exc.strerror})") from None
        raise


def _umask() -> int:
    current = os.umask(0)
    os.umask(current)
    return current


def write_text_atomic(path: str | os.PathLike, text: str, *, overwrite: bool = False) -> None:
    """Write UTF-8 ``text`` atomically (see :func:`write_bytes_atomic`)."""
    write_bytes_atomic(path, text.encode("utf-8"), overwrite=overwrite)
