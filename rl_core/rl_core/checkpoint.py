"""Checkpoints as ``.npz`` files without pickle, written atomically.

A checkpoint is a flat dict of values: numpy arrays go into the archive as they are, everything
else (numbers, strings, lists, dicts: a generator's state, counters, the config) into one JSON
document beside them. ``kind`` says what saved it (``q_learning``, ``a3c_learner``, ...) and
``format_version`` how; loading checks both and says in one sentence what does not fit, so a
file that is not ours is refused with a clear message, never with numpy's "pickled data" one.

Writing goes to a temporary file in the same directory, is flushed and fsynced, then renamed
over the target: a crash at any moment leaves either the old checkpoint or the new one. A save
that fails (a full disk) leaves the old one and no temporary file; :class:`SaveFailures` is how
a node carries on past it.
"""
from __future__ import annotations

import io
import json
import os
import zipfile

import numpy as np

from rl_core.files import atomic_file

FORMAT_VERSION = 2
_RESERVED = ('format_version', 'kind', 'json')


class CheckpointError(ValueError):
    """A file that is not a checkpoint this build can load; the message says why."""


def check_writable(path: str) -> None:
    """Raises :class:`CheckpointError` unless ``path`` can be written (its directory exists
    and is writable, and it is not a directory itself)."""
    directory = os.path.dirname(os.path.abspath(path))
    if os.path.isdir(path):
        raise CheckpointError(f'{path} is a directory')
    if not os.path.isdir(directory):
        raise CheckpointError(f'directory {directory} does not exist')
    if not os.access(directory, os.W_OK):
        raise CheckpointError(f'directory {directory} is not writable')


def save(path: str, kind: str, values: dict) -> None:
    """Writes ``values`` (arrays and JSON-able values) atomically."""
    arrays = {k: np.asarray(v) for k, v in values.items() if isinstance(v, np.ndarray)}
    plain = {k: v for k, v in values.items() if not isinstance(v, np.ndarray)}
    for key in _RESERVED:
        if key in values:
            raise ValueError(f'{key!r} is a reserved checkpoint key')
    buffer = io.BytesIO()
    np.savez(buffer, format_version=np.int64(FORMAT_VERSION), kind=np.array(kind),
             json=np.array(json.dumps(plain, sort_keys=True)), **arrays)
    with atomic_file(path, 'wb') as f:
        f.write(buffer.getvalue())


class SaveFailures:
    """Checkpoints of a running node that cannot be written (a full disk, a directory gone):
    the previous file stays as it was (the write is atomic) and nothing else stops. Each
    failure is counted (:attr:`count`, for diagnostics); the first of a streak is logged at
    ERROR, the next ones not, and the save that ends the streak at INFO."""

    def __init__(self, logger):
        self.logger = logger          # anything with .error() and .info(): rclpy's logger
        self.count = 0
        self.streak = 0               # failures since the last checkpoint written

    def attempt(self, path: str, save) -> bool:
        """Runs ``save()``; False when it raised an OSError (counted, logged once a streak)."""
        try:
            save()
        except OSError as exc:
            self.count += 1
            self.streak += 1
            if self.streak == 1:
                self.logger.error(f'checkpoint {path} not written ({exc.strerror or exc}): '
                                  f'any previous one is kept and the run goes on; the next '
                                  f'failures are counted (checkpoint_failures), not logged')
            return False
        if self.streak:
            self.logger.info(f'checkpoint {path} written again after {self.streak} that '
                             f'could not be')
        self.streak = 0
        return True


def load(path: str, kind: str | tuple[str, ...] | None = None) -> dict:
    """The values saved by :func:`save`; ``kind`` (one or several) must match."""
    try:
        data = np.load(path, allow_pickle=False)
    except FileNotFoundError:
        raise CheckpointError(f'{path}: no such file') from None
    except (OSError, ValueError, zipfile.BadZipFile, EOFError) as exc:
        raise CheckpointError(f'{path}: not a checkpoint (.npz) of this project: {exc}') \
            from None
    with data:
        if not isinstance(data, np.lib.npyio.NpzFile) or 'format_version' not in data.files \
                or 'kind' not in data.files:
            raise CheckpointError(f'{path}: not a checkpoint of this project (no format '
                                  f'version and kind)')
        version = int(data['format_version'])
        if version != FORMAT_VERSION:
            raise CheckpointError(f'{path}: checkpoint format {version}, this build reads '
                                  f'{FORMAT_VERSION}')
        saved_kind = str(data['kind'])
        wanted = (kind,) if isinstance(kind, str) else kind
        if wanted is not None and saved_kind not in wanted:
            raise CheckpointError(f'{path}: a {saved_kind} checkpoint, not '
                                  f'{" or ".join(wanted)}')
        values = json.loads(str(data['json'])) if 'json' in data.files else {}
        for key in data.files:
            if key not in _RESERVED:
                values[key] = data[key]
    values['kind'] = saved_kind
    return values
