"""Files written atomically: the new content replaces the file only once it is complete and on
disk, so a crash leaves the previous version whole (or no file), never half of one."""
from __future__ import annotations

import contextlib
import os


@contextlib.contextmanager
def atomic_file(path: str, mode: str = 'w', **kwargs):
    """A file object (``open(path, mode, **kwargs)``-like) whose content replaces ``path``
    when the block ends without an exception: temp file, fsync, rename."""
    tmp = f'{path}.tmp{os.getpid()}'
    try:
        with open(tmp, mode, **kwargs) as f:
            yield f
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.remove(tmp)
