"""Saving and reading ``.npz`` state files atomically and without pickle.

A crash while saving leaves either the old file or the new one, never half a file: the arrays
go to a temporary file in the same folder, which is flushed, fsynced and renamed over ``path``.
The file is written at exactly ``path`` (numpy's own ``savez`` would append ``.npz``).
"""
from __future__ import annotations

import os
import tempfile
import zipfile

import numpy as np


def save_npz_atomically(path: str, **arrays) -> None:
    folder = os.path.dirname(os.path.abspath(path))
    handle, tmp = tempfile.mkstemp(dir=folder, prefix='.' + os.path.basename(path) + '.',
                                   suffix='.tmp')
    try:
        with os.fdopen(handle, 'wb') as stream:
            np.savez(stream, **arrays)
            stream.flush()
            os.fsync(stream.fileno())
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    # The rename itself is durable only once the folder is synced.
    folder_fd = os.open(folder, os.O_RDONLY)
    try:
        os.fsync(folder_fd)
    finally:
        os.close(folder_fd)


def read_npz(path: str) -> dict[str, np.ndarray]:
    """Every array of an ``.npz`` file, refusing pickled objects; a file that is not an
    ``.npz`` archive raises ``ValueError`` naming the path."""
    try:
        data = np.load(path, allow_pickle=False)
    except (ValueError, zipfile.BadZipFile, EOFError) as exc:
        raise ValueError(f'{path}: not a readable .npz file ({exc})') from None
    if not isinstance(data, np.lib.npyio.NpzFile):
        raise ValueError(f'{path}: a single .npy array, not an .npz archive')
    with data:
        try:
            return {name: data[name] for name in data.files}
        except ValueError as exc:      # an object array, which only pickle could read
            raise ValueError(f'{path}: {exc}') from None
