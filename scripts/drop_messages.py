"""A copy of a one-file bag without some of a topic's messages, as a lossy link would leave it
(to try how `bag learn`, `rerun` and `analyze` report lost messages, see docs/recording.md).

    scripts/ros_env.sh python scripts/drop_messages.py BAG OUT --topic /ns/reward --numbers 500-502

Every other message, schema, channel and metadata record is copied as recorded (the MCAP
`sequence` of each kept message included); then `bag reindex OUT` writes its metadata.yaml.
"""
from __future__ import annotations

import argparse
from pathlib import Path

from rl_bag.mcap_file import McapFile
from rl_bag.writer import _Copy


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('bag')
    parser.add_argument('out')
    parser.add_argument('--topic', required=True)
    parser.add_argument('--numbers', required=True,
                        help="FIRST-LAST: the topic's messages to leave out, counted from 1")
    args = parser.parse_args()
    first, _, last = args.numbers.partition('-')
    drop = range(int(first), int(last or first) + 1)
    (source_path,) = Path(args.bag).glob('*.mcap')
    out = Path(args.out)
    out.mkdir(parents=True)
    source = McapFile(str(source_path))
    count = 0
    with open(out / source_path.name, 'wb') as stream:
        copy = _Copy(stream, source)
        for message in source.messages():
            if message.topic == args.topic:
                count += 1
                if count in drop:
                    continue
            copy.write(message)
        for name, data in source.report.metadata_records:
            copy.writer.add_metadata(name, dict(data))
        copy.writer.finish()
    print(f'wrote {out / source_path.name}: {args.topic} without its messages {first}-'
          f'{last or first} of {count}')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
