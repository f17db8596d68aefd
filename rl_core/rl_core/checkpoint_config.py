"""The checkpoint parameters a node shares with every other node that saves its state: where
to start from (``load_path``, or ``save_path`` with ``resume``), where and how often to save.

A node's config inherits :class:`CheckpointConfig` (and adds its own ``checkpoint_every``, in
its own unit: training episodes, applied gradients, ...); :meth:`CheckpointConfig.start_path`
refuses an unusable ``save_path`` at start-up, naming it.
"""
from __future__ import annotations

import os
from dataclasses import dataclass

from rl_core.checkpoint import CheckpointError, check_writable
from rl_core.config import ConfigError, ValidatedConfig, param


@dataclass(frozen=True)
class CheckpointConfig(ValidatedConfig):
    load_path: str = param('', 'Checkpoint (.npz) to start from; empty starts fresh.')
    save_path: str = param('', 'Where to write the checkpoint (.npz, atomically): '
                               'periodically (checkpoint_every / checkpoint_period), at '
                               'shutdown and, for an agent, when training ends; empty saves '
                               'nothing.')
    resume: bool = param(False, 'Start from save_path when it exists (else fresh): one '
                                'command line serves the first start and every restart.')
    checkpoint_period: float = param(0.0, 'Seconds between checkpoints (0: none).',
                                     low=0.0, high=86400.0)

    def validate(self) -> None:
        if self.resume and not self.save_path:
            raise ConfigError('resume', 'needs save_path (the checkpoint to resume from)')
        if (getattr(self, 'checkpoint_every', 0) or self.checkpoint_period) \
                and not self.save_path:
            raise ConfigError('save_path', 'checkpoint_every / checkpoint_period need a '
                                           'save_path')

    def start_path(self) -> tuple[str, str] | None:
        """(the checkpoint to start from, the parameter naming it), or None to start fresh;
        ConfigError when save_path cannot be written."""
        if self.save_path:
            try:
                check_writable(self.save_path)
            except CheckpointError as exc:
                raise ConfigError('save_path', str(exc)) from None
        if self.resume and os.path.exists(self.save_path):
            return self.save_path, 'save_path'
        return (self.load_path, 'load_path') if self.load_path else None
