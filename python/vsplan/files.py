"""Reading and writing files safely: the one bounded reader, the one atomic writer and the one
output-path guard that every vsplan reader and writer goes through (docs/security.md).

* :func:`read_bytes` / :func:`read_text`: a regular file (a FIFO, a device or a folder is refused
  at once, never waited on or read forever), at most ``max_bytes``, UTF-8 text; every message
  names the file. The engine's reader (the one the scenario, model and trajectory readers use).
* :func:`write_atomic`: the new content goes to a temporary file in the same folder, is flushed
  to disk and renamed over the target: a write that fails half way (full disk, a file size limit)
  leaves the old file as it was and says so. Nothing is written through a symbolic link.
* :func:`check_output`: an output file may be written: not a symbolic link, not an existing
  file unless ``force``.
"""

from __future__ import annotations

import contextlib
import errno
import os
import tempfile
from pathlib import Path
from typing import IO, Callable, Iterator, Union

from vsplan import _core

__all__ = ["MAX_URDF_BYTES", "MAX_LOG_BYTES", "OutputExists", "read_bytes", "read_text", "atomic_open",
           "write_atomic", "save_figure", "check_output", "os_error_message"]

MAX_URDF_BYTES = 16 << 20      # a URDF or xacro file (the largest real arms are well below 2 MiB)
MAX_LOG_BYTES = 256 << 20      # a calibration log


class OutputExists(ValueError):
    """An output file exists and overwriting was not asked for (--force), or it cannot be
    written where it is (a symbolic link)."""


def read_bytes(path: str | os.PathLike, what: str, max_bytes: int) -> bytes:
    """The bytes of a regular file of at most ``max_bytes``; ValueError naming the file (and
    what it should have been) otherwise: missing, a folder, a FIFO/device/socket, too large,
    unreadable."""
    return _core.read_regular_file(os.fspath(path), what, int(max_bytes))


def read_text(path: str | os.PathLike, what: str, max_bytes: int) -> str:
    """:func:`read_bytes` decoded as UTF-8 (a leading byte-order mark dropped); ValueError naming
    the file and the line of the first byte that is not UTF-8."""
    data = read_bytes(path, what, max_bytes)
    if data.startswith(b"\xef\xbb\xbf"):
        data = data[3:]
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as e:
        line = data.count(b"\n", 0, e.start) + 1
        hint = ""
        if data[:2] in (b"\xff\xfe", b"\xfe\xff"):
            hint = " (it looks like UTF-16: save it as UTF-8)"
        raise ValueError(f"{os.fspath(path)}: line {line}: the {what} file is not UTF-8 text "
                         f"(byte 0x{data[e.start]:02x} at offset {e.start}){hint}") from None


def os_error_message(e: OSError, path: str | os.PathLike | None = None) -> str:
    """An OSError as one line naming the file and the cause in words, not a bare [Errno N]."""
    name = errno.errorcode.get(e.errno or 0, "")
    why = {errno.ENOSPC: "no space left on the device", errno.EFBIG: "file too large (a file size limit)",
           errno.EDQUOT: "disk quota exceeded", errno.EROFS: "read-only file system",
           errno.EACCES: "permission denied", errno.EPERM: "operation not permitted",
           errno.ENOENT: "no such file or folder", errno.ENOTDIR: "a part of the path is not a folder",
           errno.EISDIR: "is a folder", errno.ELOOP: "too many symbolic links"}.get(e.errno or 0, e.strerror or str(e))
    where = os.fspath(path) if path is not None else (e.filename or "")
    return f"{where}: {why}" + (f" ({name})" if name else "")


Content = Union[str, bytes, Callable]


@contextlib.contextmanager
def atomic_open(path: str | os.PathLike, mode: str = "w", *, encoding: str = "utf-8", newline: str | None = "",
                keep_mode: bool = True) -> Iterator[IO]:
    """A file object for writing ``path`` ("w" text or "wb" binary) that writes a temporary file in
    the same folder and renames it over ``path`` when the block ends without an exception: a
    failure half way (full disk, a file size limit, Ctrl-C) leaves ``path`` as it was, the
    temporary file removed, and an OSError naming the file and the cause. A symbolic link at
    ``path`` is refused (nothing is written through it). An existing file's permissions are kept;
    a new file gets the usual ones (0666 less the umask)."""
    if mode not in ("w", "wb"):
        raise ValueError(f"atomic_open: mode 'w' or 'wb', got {mode!r}")
    path = Path(path)
    if os.path.islink(path):
        raise OutputExists(f"{path}: is a symbolic link; vsplan does not write through links (remove it or "
                           "choose another output)")
    folder = path.parent if str(path.parent) else Path(".")
    perms = None
    if keep_mode:
        try:
            perms = os.stat(path).st_mode & 0o7777
        except OSError:
            perms = None
    if perms is None:
        umask = os.umask(0)
        os.umask(umask)
        perms = 0o666 & ~umask
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=folder)
    except OSError as e:
        raise OSError(e.errno, os_error_message(e, path) + "; nothing was written") from None
    try:
        f = os.fdopen(fd, mode, **({} if mode == "wb" else {"encoding": encoding, "newline": newline}))
        with f:
            yield f
            f.flush()
            os.fsync(f.fileno())
        os.chmod(tmp, perms)
        os.replace(tmp, path)
    except BaseException as e:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        if isinstance(e, OSError) and not isinstance(e, OutputExists):
            kept = "left unchanged" if path.exists() else "not written"
            raise OSError(e.errno, os_error_message(e, path) + f"; {path} was {kept}") from None
        raise


def write_atomic(path: str | os.PathLike, content: Content, *, encoding: str = "utf-8", keep_mode: bool = True) -> Path:
    """Write ``content`` to ``path`` through :func:`atomic_open`: text (written as it is, line
    endings kept), bytes, or a function called with a binary file object to write into (e.g. a
    figure's savefig)."""
    with atomic_open(path, "wb", keep_mode=keep_mode) as f:
        if callable(content):
            content(f)
        elif isinstance(content, bytes):
            f.write(content)
        else:
            f.write(content.encode(encoding))
    return Path(path)


def save_figure(fig, path: str | os.PathLike, **savefig_kwargs) -> Path:
    """A matplotlib figure saved atomically (:func:`write_atomic`), in the format of the file's
    suffix (png when it has none)."""
    path = Path(path)
    fmt = path.suffix[1:].lower() or "png"
    return write_atomic(path, lambda f: fig.savefig(f, format=fmt, **savefig_kwargs))


def check_output(path: str | os.PathLike, force: bool) -> Path:
    """An output file may be written: refused when it is a symbolic link (even a dangling one,
    with or without ``force``) and when it exists without ``force``."""
    path = Path(path)
    if os.path.islink(path):
        raise OutputExists(f"{path}: is a symbolic link; vsplan does not write through links (remove it or "
                           "choose another output)")
    if not force and path.exists():
        raise OutputExists(f"{path}: exists; not overwritten without --force")
    return path
