"""The player's parameters, declared in one block (``ros2 run rl_bag player``)."""
from __future__ import annotations

from dataclasses import dataclass

from rl_bag.playback import parse_remaps
from rl_core.config import ConfigError, ValidatedConfig, param


@dataclass(frozen=True)
class PlayerConfig(ValidatedConfig):
    bag: str = param('', 'Bag directory (or one .mcap file) to play.')
    rate: float = param(1.0, 'Playback speed factor (2.0 plays twice as fast).',
                        low=0.0, high=1000.0, low_open=True)
    loop: bool = param(False, 'Start again from the beginning at the end.')
    start_offset: float = param(0.0, 'Seconds of the bag to skip at the start.', low=0.0,
                                high=10.0**9)
    topics: tuple[str, ...] = param((), 'Only play these topics (empty: all).')
    remap: tuple[str, ...] = param((), 'Rename topics on playback, each FROM:=TO.')
    start_paused: bool = param(False, 'Wait for ~/resume (or step with ~/play_next).')
    delay: float = param(0.0, 'Seconds to wait after creating the publishers before playing '
                              '(lets subscribers match first).', low=0.0, high=3600.0)
    depth: int = param(1000, 'History depth of the publishers of volatile topics (latched '
                             'topics keep 1, the last message, as latching does).',
                       low=1, high=1_000_000)
    linger: float = param(0.0, 'Seconds to stay up after the last message (latched topics '
                               'keep serving late subscribers meanwhile).', low=0.0,
                          high=10.0**6)

    def validate(self) -> None:
        if not self.bag:
            raise ConfigError('bag', 'no bag given')
        try:
            parse_remaps(self.remap)
        except ValueError as exc:
            raise ConfigError('remap', str(exc)) from None
