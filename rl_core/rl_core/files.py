"""Files written atomically: the new content replaces the file only once it is complete and on
disk, so a crash leaves the previous version whole (or no file), never half of one. Every file
the project writes for keeps (checkpoints, bag metadata, results, layouts) goes through here."""
from __future__ import annotations

import contextlib
import csv
import os
import tempfile


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


@contextlib.contextmanager
def atomic_file(path: str, mode: str = 'w', **kwargs):
    """A file object (``open(path, mode, **kwargs)``-like) whose content replaces ``path``
    when the block ends without an exception: a temporary file in the same directory, fsync,
    rename, then fsync of the directory (so that the rename survives a crash too). Any
    exception (an OSError of a full disk while writing, flushing or syncing) removes the
    temporary file and leaves ``path`` as it was."""
    directory = os.path.dirname(os.path.abspath(path))
    fd, tmp = tempfile.mkstemp(prefix='.' + os.path.basename(path) + '.', dir=directory)
    try:
        with os.fdopen(fd, mode, **kwargs) as f:
            os.fchmod(fd, 0o666 & ~_umask())   # mkstemp's 0600 would hide results from others
            yield f
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.remove(tmp)
    try:
        dir_fd = os.open(directory, os.O_RDONLY)
        try:
            os.fsync(dir_fd)
        finally:
            os.close(dir_fd)
    except OSError:   # a directory that cannot be opened for fsync (some filesystems)
        pass


def write_text_atomic(path: str, text: str) -> str:
    """``text`` into ``path`` atomically (UTF-8); returns ``path``."""
    with atomic_file(path, 'w', encoding='utf-8') as f:
        f.write(text)
    return path


def write_csv(path: str, rows, columns) -> str:
    """``rows`` (mappings; keys not in ``columns`` are left out) as a CSV file with a header of
    ``columns``, written atomically. Returns ``path``."""
    with atomic_file(path, 'w', newline='', encoding='utf-8') as f:
        writer = csv.DictWriter(f, fieldnames=list(columns), extrasaction='ignore')
        writer.writeheader()
        writer.writerows(rows)
    return path
