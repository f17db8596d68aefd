"""recover rewrites a crashed file into a complete MCAP; reindex rebuilds metadata.yaml."""
import os

import pytest
import yaml
from bag_fixtures import T0, write_bag
from mcap.reader import make_reader
from rosbags.highlevel import AnyReader

from rl_bag.metadata import BagMetadata
from rl_bag.reader import Bag, BagError, reindex
from rl_bag.writer import WriterOptions, recover


def crash(tmp_path, n, flush_every=50, options=None):
    """A bag whose recorder died: its last file has no summary and no footer, and half of a
    chunk is written after the last whole one; no metadata.yaml."""
    writer, sent = write_bag(tmp_path / 'crashed', n=n, close=False, flush_every=flush_every,
                             options=options)
    path = writer.current_file
    whole = os.path.getsize(path)
    writer.flush()                  # one more chunk, of which only half reaches the disk
    data = open(path, 'rb').read()
    assert data[whole] == 0x06      # the chunk record: opcode, length, body
    half = int.from_bytes(data[whole + 1:whole + 9], 'little') // 2
    with open(path, 'wb') as f:
        f.write(data[:whole + 9 + half])
    return tmp_path / 'crashed', sent, writer


def test_recover_then_reindex_give_a_bag_every_reader_reads(tmp_path):
    bag, sent, _ = crash(tmp_path, n=230)
    tolerant = Bag(str(bag)).read_all()
    # Every message of the whole chunks (the description and 200 states), none of the half.
    assert [m.data for m in tolerant[1:]] == sent[:200]
    assert not (bag / 'metadata.yaml').exists()

    lines = recover(str(bag))
    assert len(lines) == 1 and 'rewrote it complete' in lines[0] and \
        'crashed_0.mcap.damaged' in lines[0]
    assert sorted(os.listdir(bag)) == ['crashed_0.mcap', 'crashed_0.mcap.damaged']
    with open(bag / 'crashed_0.mcap', 'rb') as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        assert summary.statistics.message_count == len(tolerant)
        seeking = [(c.topic, m.log_time, m.data) for _, c, m in
                   reader.iter_messages(log_time_order=False)]
        records = {m.name: m.metadata for m in reader.iter_metadata()}
    assert seeking == [(m.topic, m.log_time, m.data) for m in tolerant]
    assert records['rl_bag.run'] == {'git_commit': 'abc', 'seed': '3'}
    inside = yaml.safe_load(records['rosbag2']['serialized_metadata'])
    assert inside['message_count'] == len(tolerant)
    assert inside['relative_file_paths'] == ['crashed_0.mcap']

    metadata, notes = reindex(str(bag))
    assert notes == [] and metadata.message_count == len(tolerant)
    on_disk = BagMetadata.read(str(bag))
    assert on_disk == metadata and on_disk.starting_time == T0
    counts = {t.name: t.message_count for t in on_disk.topics}
    assert counts == {'/run/description': 1, '/run/state': len(tolerant) - 1}
    with AnyReader([bag]) as reader:
        assert [bytes(raw) for _, _, raw in reader.messages()] == [m.data for m in tolerant]
    assert Bag(str(bag)).read_all() == tolerant and recover(str(bag)) == \
        ['crashed_0.mcap: closed properly, left as it is']


def test_reindex_of_a_split_bag_equals_what_the_writer_wrote(tmp_path):
    writer, _ = write_bag(tmp_path / 'split', n=3000, flush_every=100,
                          options=WriterOptions(max_file_size=64 * 1024, compression='none'))
    written = BagMetadata.read(str(tmp_path / 'split'))
    os.remove(tmp_path / 'split' / 'metadata.yaml')
    metadata, notes = reindex(str(tmp_path / 'split'))
    assert notes == [] and len(metadata.files) > 2
    assert metadata == written


def test_a_crashed_split_bag_keeps_its_closed_files_and_reindex_warns_before_recover(tmp_path):
    bag, sent, _ = crash(tmp_path, n=3050, flush_every=100,
                         options=WriterOptions(max_file_size=64 * 1024, compression='none'))
    _, notes = reindex(str(bag))
    assert len(notes) == 1 and 'run recover' in notes[0]
    lines = recover(str(bag))
    assert all('left as it is' in line for line in lines[:-1]) and 'rewrote' in lines[-1]
    metadata, notes = reindex(str(bag))
    assert notes == [] and metadata.message_count == len(Bag(str(bag)).read_all())
    with AnyReader([bag]) as reader:
        assert reader.message_count == metadata.message_count


@pytest.mark.parametrize('content', [b'', b'\x89MCAP', b'not a bag at all, not at all'])
def test_files_that_are_no_mcap_give_a_bag_error(tmp_path, content):
    (tmp_path / 'bad').mkdir()
    (tmp_path / 'bad' / 'bad_0.mcap').write_bytes(content)
    with pytest.raises(BagError):
        recover(str(tmp_path / 'bad'))
    with pytest.raises(BagError):
        reindex(str(tmp_path / 'bad'))
