"""Atomic file writes: a temporary file beside the target, then a rename — never a half-written file."""

from __future__ import annotations

import errno
import os
import stat
import tempfile
from pathlib import Path
from typing import BinaryIO, Callable


def write_atomic(path, write: Callable[[BinaryIO], None]) -> Path:
    """Call `write(f)` on a temporary file in the target's folder, then rename it over `path`.
    On any error nothing is left and a previous file is untouched.

    What is renamed over is the file `path` names, not a symbolic link to it (the link stays);
    a previous file's permissions carry over (mkstemp's 0600 otherwise: ordinary ones), and one
    this process may not write is refused, as writing into it would be. A target
    that is a device or a pipe (`-o /dev/null`, a FIFO) is written in place: renaming over it
    would replace the device node with a regular file."""
    path = Path(path)
    try:
        mode = os.stat(path).st_mode  # through links, /dev/stdout's to a pipe among them
    except FileNotFoundError:
        mode = None
    if mode is not None and stat.S_ISDIR(mode):
        raise IsADirectoryError(errno.EISDIR, os.strerror(errno.EISDIR), str(path))
    if mode is not None and not stat.S_ISREG(mode):
        with open(path, "wb") as f:
            write(f)
        return path
    target = Path(os.path.realpath(path))
    if mode is not None and not os.access(target, os.W_OK):  # a read-only result stays protected
        raise PermissionError(errno.EACCES, os.strerror(errno.EACCES), str(path))
    fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=target.parent)
    try:
        with os.fdopen(fd, "wb") as f:
            write(f)
        if mode is None:
            umask = os.umask(0)
            os.umask(umask)
            os.chmod(tmp, 0o666 & ~umask)
        else:
            os.chmod(tmp, stat.S_IMODE(mode))
        os.replace(tmp, target)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise
    return path
