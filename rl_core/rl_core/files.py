"""Writing files so that a crash never leaves half of one."""
from __future__ import annotations

import os


def write_text_atomic(path: str, text: str) -> str:
    """Writes ``text`` to a temporary file beside ``path``, fsyncs it and renames it over
    ``path``: a reader sees the old file or the whole new one. Returns ``path``."""
    tmp = path + '.tmp'
    with open(tmp, 'w', encoding='utf-8') as f:
        f.write(text)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)
    return path
