"""Bags written by BagWriter: read by rosbags and mcap_ros2, split, cut off and corrupted."""
import os
import shutil
from pathlib import Path

import pytest
import yaml
from bag_fixtures import SOURCE, STREAM, T0, write_bag
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rosbags.highlevel import AnyReader

from rl_bag.reader import Bag, BagError
from rl_bag.writer import BagExistsError, BagWriter, WriterOptions
from rl_runtime.qos_profiles import serialize_profiles

def test_layout_metadata_and_third_party_readers(tmp_path):
    bag = tmp_path / 'demo'
    _, sent = write_bag(bag)
    assert sorted(os.listdir(bag)) == ['demo_0.mcap', 'metadata.yaml']
    info = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert info['version'] == 9 and info['storage_identifier'] == 'mcap'
    assert info['message_count'] == 201 and info['relative_file_paths'] == ['demo_0.mcap']
    counts = {t['topic_metadata']['name']: t['message_count']
              for t in info['topics_with_message_count']}
    assert counts == {'/run/state': 200, '/run/description': 1}
    assert info['starting_time']['nanoseconds_since_epoch'] == T0
    assert info['duration']['nanoseconds'] == 200 * 1_000_000

    with AnyReader([bag]) as reader:
        conns = {c.topic: c for c in reader.connections}
        assert conns['/run/description'].ext.offered_qos_profiles[0].durability.name == \
            'TRANSIENT_LOCAL'
        decoded = [(c.topic, reader.deserialize(raw, c.msgtype))
                   for c, _, raw in reader.messages()]
    assert len(decoded) == 201
    assert [m.data.tolist() for t, m in decoded if t == '/run/state'][-1] == [0, 199, 0, 3]

    with open(bag / 'demo_0.mcap', 'rb') as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        header = reader.get_header()
        assert header.profile == 'ros2'
        summary = reader.get_summary()
        channels = {c.topic: c for c in summary.channels.values()}
        schemas = summary.schemas
        metadata = {m.name: m.metadata for m in reader.iter_metadata()}
        log_times = [m.log_time for _, _, m, _ in reader.iter_decoded_messages()]
    state = channels['/run/state']
    assert state.message_encoding == 'cdr'
    assert state.metadata == {'offered_qos_profiles': serialize_profiles([STREAM]),
                              'topic_type_hash': SOURCE.type_hash(
                                  'std_msgs/msg/Float64MultiArray')}
    schema = schemas[state.schema_id]
    assert (schema.name, schema.encoding) == ('std_msgs/msg/Float64MultiArray', 'ros2msg')
    assert schema.data.decode() == SOURCE.get('std_msgs/msg/Float64MultiArray').text
    assert 'serialized_metadata' in metadata['rosbag2']
    assert yaml.safe_load(metadata['rosbag2']['serialized_metadata'])['message_count'] == 201
    assert metadata['rl_bag.run'] == {'git_commit': 'abc', 'seed': '3'}
    assert log_times == sorted(log_times)
    # Chunks are zstd-compressed.
    with open(bag / 'demo_0.mcap', 'rb') as f:
        assert {c.compression for c in make_reader(f).get_summary().chunk_indexes} == {'zstd'}


def test_existing_directory_is_refused(tmp_path):
    (tmp_path / 'taken').mkdir()
    with pytest.raises(BagExistsError):
        BagWriter(str(tmp_path / 'taken'))


def test_split_by_size_and_duration(tmp_path):
    _, sent = write_bag(tmp_path / 'big', n=3000, flush_every=100,
                        options=WriterOptions(max_file_size=64 * 1024, compression='none'))
    files = sorted(os.listdir(tmp_path / 'big'))
    assert len(files) > 2 and files[0] == 'big_0.mcap' and 'big_1.mcap' in files
    with AnyReader([tmp_path / 'big']) as reader:
        assert reader.message_count == 3001
        # Every file declares every topic, so each one is readable alone.
        assert {c.topic for c in reader.connections} == {'/run/state', '/run/description'}
    for name in files:
        if name.endswith('.mcap'):
            with open(tmp_path / 'big' / name, 'rb') as f:
                assert len(make_reader(f).get_summary().channels) == 2
    assert [m.data for m in Bag(str(tmp_path / 'big')).messages(['/run/state'])] == sent

    write_bag(tmp_path / 'timed', n=1000,
              options=WriterOptions(max_file_duration=300_000_000))
    meta = yaml.safe_load((tmp_path / 'timed' / 'metadata.yaml').read_text())
    files = meta['rosbag2_bagfile_information']['files']
    assert len(files) == 4
    assert all(f['duration']['nanoseconds'] <= 300_000_000 for f in files)
    assert sum(f['message_count'] for f in files) == 1001


def test_a_file_cut_off_anywhere_yields_everything_up_to_the_last_flush(tmp_path):
    writer, sent = write_bag(tmp_path / 'live', n=230, close=False, flush_every=50)
    path = writer.current_file
    flushed = os.path.getsize(path)     # 200 state messages are on disk, 30 are not
    data = Path(path).read_bytes()
    for cut in (flushed, flushed - 1, flushed - 100, len(data) // 2):
        broken = tmp_path / f'cut_{cut}.mcap'
        broken.write_bytes(data[:cut])
        bag = Bag(str(broken))
        got = [m.data for m in bag.messages(['/run/state'])]
        assert got == sent[:len(got)]
        if cut == flushed:
            assert len(got) == 200
        assert not bag.complete and 'not closed' in bag.recovery_note()
    writer.close()


def test_a_corrupt_chunk_is_skipped_and_reported(tmp_path):
    write_bag(tmp_path / 'ok', n=200, flush_every=50)
    path = tmp_path / 'ok' / 'ok_0.mcap'
    raw = bytearray(path.read_bytes())
    with open(path, 'rb') as f:
        chunk = make_reader(f).get_summary().chunk_indexes[1]
    middle = chunk.chunk_start_offset + chunk.chunk_length - 20
    raw[middle:middle + 8] = b'\xff' * 8
    broken = tmp_path / 'broken.mcap'
    broken.write_bytes(bytes(raw))
    bag = Bag(str(broken))
    got = bag.read_all(['/run/state'])
    assert 0 < len(got) < 200
    assert bag.reports[0].bad_chunks == 1 and 'corrupt chunk' in bag.recovery_note()


@pytest.mark.parametrize('content,message', [
    (b'', 'empty'),
    (b'hello, not a bag at all' * 10, 'not an MCAP file'),
    (b'\x89MCAP0\r\n', 'no MCAP header'),
    (b'\x89MCAP', 'only 5 bytes: too short to be an MCAP file'),
    (b'\x89MC', 'only 3 bytes: too short to be an MCAP file'),
    (b'\x89MCAP0\r\n\x01\x05', 'not a readable MCAP file'),
])
def test_unreadable_files_raise_a_clear_bag_error(tmp_path, content, message):
    path = tmp_path / 'bad.mcap'
    path.write_bytes(content)
    with pytest.raises(BagError, match=message):
        Bag(str(path)).read_all()


def test_missing_paths_and_empty_directories(tmp_path):
    with pytest.raises(BagError, match='no such file'):
        Bag(str(tmp_path / 'nope'))
    (tmp_path / 'empty').mkdir()
    with pytest.raises(BagError, match='no .mcap files'):
        Bag(str(tmp_path / 'empty'))


def test_a_crashed_bag_directory_without_metadata_yaml_is_read(tmp_path):
    write_bag(tmp_path / 'crashed', n=100)
    os.remove(tmp_path / 'crashed' / 'metadata.yaml')
    shutil.copy(tmp_path / 'crashed' / 'crashed_0.mcap', tmp_path / 'copy.mcap')
    assert len(Bag(str(tmp_path / 'crashed')).read_all()) == 101


def test_a_damaged_summary_falls_back_to_the_linear_scan(tmp_path):
    _, sent = write_bag(tmp_path / 'ok', n=200, flush_every=50)
    raw = bytearray((tmp_path / 'ok' / 'ok_0.mcap').read_bytes())
    # The footer: opcode, length, summary_start, summary_offset_start, crc, then the magic.
    footer = len(raw) - 8 - (1 + 8 + 8 + 8 + 4)
    raw[footer + 9:footer + 17] = (len(raw) - 3).to_bytes(8, 'little')   # points at garbage
    broken = tmp_path / 'summary.mcap'
    broken.write_bytes(bytes(raw))
    bag = Bag(str(broken))
    assert [m.data for m in bag.messages(['/run/state'])] == sent
    assert bag.complete and bag.reports[0].messages == 201
