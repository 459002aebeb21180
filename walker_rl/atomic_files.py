"""Files replaced whole: written under a fresh name beside the target, then moved onto it.

A crash mid-write leaves the old file intact. The temporary file is created new
(``tempfile.mkstemp``, ``O_EXCL``), so a symbolic link planted in the run directory under a
predictable temporary name is never written through.
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import IO, Any


def replace_file(
    path: str | Path, write: Callable[[IO[Any]], None], binary: bool = False, fsync: bool = False
) -> Path:
    """Calls ``write(file)`` on a new file beside ``path``, then moves it onto ``path``.

    Examples:
        >>> import tempfile
        >>> from pathlib import Path
        >>> target = Path(tempfile.mkdtemp()) / "notes.txt"
        >>> _ = replace_file(target, lambda file: file.write("walked 300\\n"))
        >>> target.read_text()
        'walked 300\\n'
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        os.chmod(tmp, 0o666 & ~_umask())  # mkstemp makes the file private; match open()
        with os.fdopen(fd, "wb" if binary else "w", **({} if binary else {"newline": ""})) as file:
            write(file)
            if fsync:
                file.flush()
                os.fsync(file.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def _umask() -> int:
    """The process's umask, read without setting it where Linux shows it (another thread
    creating a file meanwhile would otherwise get mode 0o666)."""
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("Umask:"):
                return int(line.split()[1], 8)
    except OSError:
        pass
    mask = os.umask(0)
    os.umask(mask)
    return mask
