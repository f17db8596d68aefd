"""``ros2 run rl_bag recover BAG``: repairs, in place, the files of a bag cut off by a crash.

Each ``.mcap`` of the bag that was not closed properly (no summary, no footer: a recorder killed
with SIGKILL, or one that could not even seal its file on a full disk) is rewritten as a
complete MCAP: every message of its readable chunks with its schemas, channels (QoS and type
hash as recorded) and metadata records, a ``rosbag2`` record that tells what the bag now holds,
the summary and the footer, so every reader (rosbags, mcap's seeking reader, ros2 bag) reads
it. The damaged original stays beside it as ``NAME.mcap.damaged``, a name no reader picks up;
files closed properly are left as they are. ``reindex BAG`` then rebuilds metadata.yaml.

A copy that cannot be written (a full disk) is removed again: that file is left exactly as it
was, and one line says so (exit status 1). A killed recorder's reserve file (``.reserve``, its
room to close the bag) is deleted first: that room is what the copy needs.
"""
from __future__ import annotations

import argparse
import contextlib
import os

from mcap.writer import Writer

from rl_bag.bag_index import MetadataBuilder
from rl_bag.cli_common import guarded
from rl_bag.mcap_file import BagError, FileReport, McapFile
from rl_bag.metadata import ROSBAG2_RECORD
from rl_bag.reindex import mcap_files
from rl_bag.writer import COMPRESSIONS, LIBRARY, PROFILE, RESERVE_NAME, WriterOptions

DAMAGED_SUFFIX = '.damaged'


def damaged_name(path: str) -> str:
    """``NAME.mcap.damaged`` (``.damaged.2``, ... when taken): no reader lists it."""
    candidate, n = path + DAMAGED_SUFFIX, 1
    while os.path.exists(candidate):
        n += 1
        candidate = f'{path}{DAMAGED_SUFFIX}.{n}'
    return candidate


class _Copy:
    """The rewritten file: schemas and channels copied as recorded, registered on first use."""

    def __init__(self, stream, source: McapFile):
        options = WriterOptions()
        self.writer = Writer(stream, chunk_size=options.chunk_size,
                             compression=COMPRESSIONS[options.compression])
        self.writer.start(profile=source.report.profile or PROFILE, library=LIBRARY)
        self.source = source
        self.schema_ids: dict[int, int] = {}
        self.channel_ids: dict[str, int] = {}

    def channel_id(self, topic: str) -> int:
        if topic not in self.channel_ids:
            channel = next(c for c in self.source.channels.values() if c.topic == topic)
            schema_id = 0
            if channel.schema is not None:
                if channel.schema.id not in self.schema_ids:
                    self.schema_ids[channel.schema.id] = self.writer.register_schema(
                        channel.schema.name, channel.schema.encoding, channel.schema.data)
                schema_id = self.schema_ids[channel.schema.id]
            self.channel_ids[topic] = self.writer.register_channel(
                topic, channel.message_encoding, schema_id, dict(channel.metadata))
        return self.channel_ids[topic]

    def write(self, message) -> None:
        self.writer.add_message(channel_id=self.channel_id(message.topic),
                                log_time=message.log_time, data=message.data,
                                publish_time=message.publish_time, sequence=message.sequence)


def rewrite(path: str, builder: MetadataBuilder, relative_path: str) -> tuple[FileReport, str]:
    """Rewrites one damaged file in place; returns its report and where the original went."""
    source = McapFile(path)
    tmp = path + '.recovering'
    if os.path.exists(tmp):
        os.remove(tmp)      # left by a recover that was itself interrupted
    try:
        report = _write_copy(tmp, source, builder, relative_path)
        damaged = damaged_name(path)
        os.link(path, damaged)      # the original is never absent, nor is NAME.mcap
    except OSError as exc:
        with contextlib.suppress(FileNotFoundError):
            os.remove(tmp)          # no partial copy: the damaged file stays as it was
        raise BagError(f'{path}: cannot write its repaired copy ({exc.strerror or exc}); '
                       f'nothing was changed: free some space, or copy the bag to a disk '
                       f'with room and recover it there') from None
    os.replace(tmp, path)
    directory = os.open(os.path.dirname(os.path.abspath(path)), os.O_RDONLY)
    try:
        os.fsync(directory)
    finally:
        os.close(directory)
    return report, damaged


def _write_copy(tmp: str, source: McapFile, builder: MetadataBuilder, relative_path: str):
    with open(tmp, 'xb') as stream:
        copy = _Copy(stream, source)
        report = builder.add_file(source, relative_path, copy.write)
        for channel in source.channels.values():
            copy.channel_id(channel.topic)          # topics that kept no message
        for name, data in report.metadata_records:
            if name != ROSBAG2_RECORD:
                copy.writer.add_metadata(name, data)
        copy.writer.add_metadata(ROSBAG2_RECORD,
                                 {'serialized_metadata': builder.metadata.serialized()})
        copy.writer.finish()
        stream.flush()
        os.fsync(stream.fileno())
    return report


def recover(path: str) -> list[str]:
    """Repairs every damaged file of a bag directory (or the one ``.mcap`` given); one line
    per file says what was done."""
    if os.path.isfile(path):
        bag_dir, names = os.path.dirname(path) or '.', [os.path.basename(path)]
    else:
        bag_dir, names = path, mcap_files(path)
    builder, lines = MetadataBuilder(), []
    with contextlib.suppress(FileNotFoundError):
        os.remove(os.path.join(bag_dir, RESERVE_NAME))   # a killed recorder's: room to work
    for name in names:
        file_path = os.path.join(bag_dir, name)
        if McapFile(file_path).closed():
            report = builder.add_file(McapFile(file_path), name)
            lines.append(f'{name}: closed properly, left as it is' + (
                f' ({report.bad_chunks} corrupt chunk(s), which every reader here skips: '
                f'{"; ".join(report.chunk_errors)})' if report.bad_chunks else ''))
            continue
        report, damaged = rewrite(file_path, builder, name)
        skipped = f', {report.bad_chunks} corrupt chunk(s) skipped' if report.bad_chunks else ''
        lines.append(
            f'{name}: not closed ({report.stop_reason or "its summary is unreadable"}); rewrote it complete with the '
            f'{report.messages} messages of its first {report.good_bytes} of {report.size} '
            f'bytes{skipped}, plus summary and footer; the original is kept as '
            f'{os.path.basename(damaged)}')
    return lines


def main(args=None) -> int:
    parser = argparse.ArgumentParser(prog='recover', description=__doc__.split('\n')[0])
    parser.add_argument('bag', help='bag directory or one .mcap file')
    options = parser.parse_args(args)

    def body() -> int:
        for line in recover(options.bag):
            print(line)
        if os.path.isdir(options.bag):
            print(f'now rebuild its metadata.yaml: ros2 run rl_bag reindex {options.bag}')
        return 0

    return guarded('recover', body)


if __name__ == '__main__':
    raise SystemExit(main())
