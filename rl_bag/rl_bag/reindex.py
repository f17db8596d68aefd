"""``ros2 run rl_bag reindex BAG``: rebuilds ``BAG/metadata.yaml`` from the bag's ``.mcap``
files, like ``ros2 bag reindex`` (after a crash, or after ``recover``)."""
from __future__ import annotations

import argparse
import os
import sys

from rl_bag.bag_index import MetadataBuilder
from rl_bag.cli_common import guarded
from rl_bag.mcap_file import BagError, McapFile
from rl_bag.metadata import METADATA_FILENAME, BagMetadata
from rl_bag.reader import mcap_names


def mcap_files(bag_dir: str) -> list[str]:
    """The directory's ``.mcap`` files in split order; any metadata.yaml is ignored: it is
    what gets rebuilt."""
    if not os.path.isdir(bag_dir):
        raise BagError(f'{bag_dir}: not a bag directory')
    names = mcap_names(bag_dir)
    if not names:
        raise BagError(f'{bag_dir}: no .mcap files in this directory')
    return names


def reindex(bag_dir: str) -> tuple[BagMetadata, list[str]]:
    """Writes metadata.yaml (atomically); returns it and a note per damaged file."""
    builder, notes = MetadataBuilder(), []
    for name in mcap_files(bag_dir):
        report = builder.add_file(McapFile(os.path.join(bag_dir, name)), name)
        if not report.complete or report.bad_chunks:
            notes.append(f'{name} is damaged ({report.stop_reason or "corrupt chunks"}): '
                         f'indexed the {report.messages} messages that can be read; '
                         f'run recover {bag_dir} to repair it')
    builder.metadata.write(bag_dir)
    return builder.metadata, notes


def main(args=None) -> int:
    parser = argparse.ArgumentParser(prog='reindex', description=__doc__.split('\n')[0])
    parser.add_argument('bag', help='bag directory')
    options = parser.parse_args(args)

    def body() -> int:
        metadata, notes = reindex(options.bag)
        print(f'wrote {os.path.join(options.bag, METADATA_FILENAME)}: '
              f'{metadata.message_count} messages on {len(metadata.topics)} topics in '
              f'{len(metadata.files)} file(s), {metadata.duration / 1e9:.3f} s')
        for note in notes:
            print(f'warning: {note}', file=sys.stderr)
        return 0

    return guarded('reindex', body)


if __name__ == '__main__':
    raise SystemExit(main())
