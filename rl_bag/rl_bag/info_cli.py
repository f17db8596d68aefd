"""``ros2 run rl_bag info BAG``: what ``ros2 bag info`` prints, for any bag or .mcap file,
including one cut off by a crash (then it says how much was recovered)."""
from __future__ import annotations

import argparse
import os
import sys
import time
from collections import Counter

from rl_bag.bag_index import recorded_metadata
from rl_bag.cli_common import guarded
from rl_bag.reader import Bag


def _size(n: int) -> str:
    for unit in ('B', 'KiB', 'MiB', 'GiB'):
        if n < 1024 or unit == 'GiB':
            return f'{n:.1f} {unit}' if unit != 'B' else f'{n} B'
        n /= 1024
    return f'{n:.1f} TiB'


def _stamp(ns: int) -> str:
    seconds, rest = divmod(ns, 10**9)
    return (time.strftime('%b %d %Y %H:%M:%S', time.localtime(seconds)) +
            f'.{rest // 10**6:03d} ({seconds}.{rest // 10**6:03d})')


def describe(path: str) -> str:
    bag = Bag(path)
    counts, first, last = Counter(), None, None
    for message in bag.messages():
        counts[message.topic] += 1
        first = message.log_time if first is None else min(first, message.log_time)
        last = message.log_time if last is None else max(last, message.log_time)
    profiles = {r.profile for r in bag.reports}
    recorded = [m for r in bag.reports if (m := recorded_metadata(r.metadata_records))]
    distro = next((m.ros_distro for m in recorded if m.ros_distro), '')
    topics = sorted(set(counts) | set(bag.channels))
    lines = [
        'Files:             ' + '\n                   '.join(
            os.path.basename(f) for f in bag.files),
        f'Bag size:          {_size(sum(os.path.getsize(f) for f in bag.files))}',
        'Storage id:        mcap' + ('' if profiles == {'ros2'} else
                                     f' (profile {", ".join(sorted(profiles)) or "?"})'),
        f'ROS Distro:        {distro or "unknown"}',
    ]
    if first is None:
        lines += ['Duration:          0.000s', 'Start:             n/a', 'End:               n/a']
    else:
        lines += [f'Duration:          {(last - first) / 1e9:.3f}s',
                  f'Start:             {_stamp(first)}',
                  f'End:               {_stamp(last)}']
    lines.append(f'Messages:          {sum(counts.values())}')
    width = max((len(t) for t in topics), default=0)
    entries = []
    for topic in topics:
        channel = bag.channels.get(topic)
        kind = channel.schema.name if channel and channel.schema else '?'
        fmt = channel.message_encoding if channel else '?'
        entries.append(f'Topic: {topic:<{width}} | Type: {kind} | Count: {counts[topic]} | '
                       f'Serialization Format: {fmt}')
    lines.append('Topic information: ' + '\n                   '.join(entries))
    note = bag.recovery_note()
    if note:
        lines.append('Recovered:         ' + '\n                   '.join(note.splitlines()))
    return '\n'.join(lines) + '\n'


def main(args=None) -> int:
    parser = argparse.ArgumentParser(prog='info', description=__doc__.split('\n')[0])
    parser.add_argument('bag', nargs='+', help='bag directory or .mcap file')
    options = parser.parse_args(args)

    def body() -> int:
        for index, path in enumerate(options.bag):
            text = describe(path)
            sys.stdout.write(('\n' if index else '') + text)   # a blank line between bags
        return 0

    return guarded('info', body)


if __name__ == '__main__':
    raise SystemExit(main())
