"""Files written whole or not at all: a temporary name in the same folder, then a rename.

A process killed at any moment (even SIGKILL) leaves either the previous file or the
new one under a name, never part of one: :func:`write_files` writes every file under a
temporary name (``.<name>.tmp-<random>``), then renames them in the order given
(``os.replace``, atomic on POSIX and Windows within one file system). Temporary files
a killed process left behind are removed by :func:`remove_stale_temps`.
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Mapping
from pathlib import Path

TEMP_MARK = ".tmp-"
"""Part of every temporary name (``.<name>.tmp-<random>``)."""


def _temp_for(path: Path) -> Path:
    """A new, empty temporary file beside ``path`` (same folder, so the rename is atomic)."""
    handle, name = tempfile.mkstemp(prefix=f".{path.name}{TEMP_MARK}", dir=path.parent)
    os.close(handle)
    os.chmod(name, _FILE_MODE & ~_umask())  # mkstemp's 0600: as open() would make it
    return Path(name)


_FILE_MODE = 0o666
"""The mode ``open()`` asks for a new file, before the umask."""


def _umask() -> int:
    """The process's umask (read by setting it and setting it back)."""
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def write_files(files: Mapping[Path, bytes]) -> None:
    """Write every ``path -> bytes`` under a temporary name, then rename each into place,
    in the mapping's order (put the file that marks the set complete last). On an error
    the temporary files are removed and the files in place are left as they were."""
    temps: dict[Path, Path] = {}
    try:
        for path, data in files.items():
            path.parent.mkdir(parents=True, exist_ok=True)
            temp = _temp_for(path)
            temps[path] = temp
            with open(temp, "wb") as handle:
                handle.write(data)
                handle.flush()
                os.fsync(handle.fileno())
        for path, temp in temps.items():
            os.replace(temp, path)
    finally:
        for temp in temps.values():
            if temp.exists():
                temp.unlink()


def write_bytes(path: str | Path, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically; returns the path."""
    path = Path(path)
    write_files({path: data})
    return path


def write_text(path: str | Path, text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` atomically; returns the path."""
    return write_bytes(path, text.encode("utf-8"))


def remove_stale_temps(folder: str | Path) -> list[Path]:
    """Remove the temporary files (``.<name>.tmp-*``) a killed process left in ``folder``
    (not below it); returns those removed."""
    folder = Path(folder)
    if not folder.is_dir():
        return []
    stale = [p for p in folder.glob(f".*{TEMP_MARK}*") if p.is_file()]
    for path in stale:
        path.unlink(missing_ok=True)
    return stale
