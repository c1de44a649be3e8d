"""Writing an output file so that readers never see half of it and a failed write leaves the
old file in place: write a temporary file beside it, then rename it over it."""
from __future__ import annotations

import errno
import os
import stat
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path


@contextmanager
def replacing(path: str | os.PathLike) -> Iterator[str]:
    """Yield the name of a temporary file beside `path` to write; on success it replaces `path`
    with the permissions of an ordinary new file (mkstemp's are private), on failure it is removed.

    A symbolic link stays one: the file it names is replaced. What is neither a file nor a
    directory (/dev/null, /dev/stdout, a pipe) is written in place: renaming over it would put
    a file where the device was (as root, /dev/null itself), and nothing half-written can stay
    in a stream. A directory is an IsADirectoryError."""
    try:
        mode: int | None = os.stat(path).st_mode      # (through links, /dev/stdout's too)
    except FileNotFoundError:
        mode = None
    if mode is not None and stat.S_ISDIR(mode):
        raise IsADirectoryError(errno.EISDIR, "is a directory, not a file to write", os.fspath(path))
    if mode is not None and not stat.S_ISREG(mode):
        yield os.fspath(path)
        return
    target = Path(path).resolve()
    fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=target.suffix, dir=target.parent)
    os.close(fd)
    try:
        yield tmp
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)
        os.replace(tmp, target)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
