"""The recorder's parameters, declared in one block (``ros2 run rl_bag recorder``)."""
from __future__ import annotations

import re
import time
from dataclasses import dataclass

from rl_core.config import ConfigError, ValidatedConfig, param


@dataclass(frozen=True)
class RecorderConfig(ValidatedConfig):
    output: str = param('', 'Bag directory to create, as ros2 bag record -o (it must not '
                            'exist); empty: rosbag2_YYYY_MM_DD-HH_MM_SS in the working '
                            'directory.')
    topics: tuple[str, ...] = param((), 'Topics to record (relative names resolve in the '
                                        "node's namespace). With topics and regex both empty "
                                        'every topic of the namespace is recorded.')
    regex: str = param('', 'Also record every topic whose full name matches this regular '
                           'expression (searched, as ros2 bag record --regex).')
    exclude_regex: str = param('^/(rosout|parameter_events)$',
                               'Topics matching this are not recorded unless listed in '
                               'topics; the default leaves out the graph-wide logging and '
                               'parameter-event topics.')
    max_bag_size: int = param(0, 'Split the bag into a new file when the current one reaches '
                                 'this many bytes (0: never).', low=0, high=2**62)
    max_bag_duration: float = param(0.0, 'Split the bag into a new file after this many '
                                         'seconds of messages in the current one (0: never).',
                                    low=0.0, high=10.0**9)
    compression: str = param('zstd', 'Chunk compression.', choices=('zstd', 'none'))
    flush_period: float = param(0.5, 'Seconds between flushes to disk; a crash loses at most '
                                     'this much.', low=0.01, high=1.0)
    poll_period: float = param(0.02, 'Seconds between takes of everything waiting on the '
                                     'subscriptions (they hold depth messages meanwhile).',
                               low=0.001, high=0.5)
    discovery_period: float = param(0.2, 'Seconds between looks for new topics and nodes.',
                                    low=0.01, high=60.0)
    depth: int = param(10000, 'History depth of every subscription: how many messages may '
                              'wait while the recorder is busy before any is lost.',
                       low=1, high=1_000_000)
    ready_file: str = param('', 'File written once the recorder is subscribed to the '
                                "contract's topics: a start-up handshake for launchers.")
    eval_per_env: int = param(0, 'The evaluation episodes the launcher samples per env: the '
                                 'first this many each env started (the demo: '
                                 '--eval-episodes / num_envs, rounded up), kept in the run '
                                 'metadata: analyze\'s headline takes the same. 0: as many '
                                 'as every env has finished.', low=0, high=2**31)
    git_dir: str = param('', 'Directory whose git commit is stored in the run metadata; '
                             'empty: the working directory.')

    def validate(self) -> None:
        for name in ('regex', 'exclude_regex'):
            try:
                re.compile(getattr(self, name))
            except re.error as exc:
                raise ConfigError(name, f'not a regular expression: {exc}') from None


def default_bag_name() -> str:
    return time.strftime('rosbag2_%Y_%m_%d-%H_%M_%S')
