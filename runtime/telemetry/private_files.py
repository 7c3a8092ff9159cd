"""Recordings are the operator's alone: folders 0700, files 0600, never through a symlink.

rerun's file sink and `rerun rrd merge` create their files with the process umask
(0644 in 0755 folders, readable by every local user). Creating the file first, owner-only,
makes rerun truncate a file that already has the right mode (truncation keeps the mode),
whatever the umask.
"""

from __future__ import annotations

import errno
import os
import stat
from pathlib import Path

from runtime.errors import TelemetryError


def make_private_folders(folder: Path) -> None:
    """Create `folder` and its missing parents 0700; existing folders are left as they are."""
    missing = []
    while not os.path.lexists(folder):
        missing.append(folder)
        folder = folder.parent
    for path in reversed(missing):
        try:
            os.mkdir(path, 0o700)
            os.chmod(path, 0o700)  # mkdir's mode is filtered by the umask
        except FileExistsError:
            pass  # made meanwhile


def create_private_file(path: Path) -> None:
    """Make `path` an owner-only (0600) regular file before a writer opens it.

    Raises:
        TelemetryError: the path is a symbolic link, not a regular file, or not ours
            (another user may have planted it), or cannot be created.
    """
    make_private_folders(path.parent)
    if os.path.islink(path):  # said in words before the kernel says ELOOP or EACCES
        raise TelemetryError(f"recording {path}: is a symbolic link; a recording is written only to a "
                             "regular file of yours or a new path: choose another path")
    flags = os.O_WRONLY | os.O_CREAT | os.O_NOFOLLOW | os.O_CLOEXEC | os.O_NONBLOCK
    try:
        fd = os.open(path, flags, 0o600)
    except OSError as exc:
        why = "it is a symbolic link" if exc.errno == errno.ELOOP else exc.strerror or str(exc)
        raise TelemetryError(f"recording {path}: cannot be created: {why}; choose another path") from None
    try:
        info = os.fstat(fd)
        if not stat.S_ISREG(info.st_mode) or info.st_uid != os.getuid():
            raise TelemetryError(f"recording {path}: not a regular file of yours; choose another path")
        os.fchmod(fd, 0o600)
    finally:
        os.close(fd)
