"""A full disk: the writer closes the bag at what is on disk, readable by every reader without
recover; recover on a full disk leaves no partial file. On a real full filesystem (a small
tmpfs, mounted when the test runs as root) and, for the rarer failures, a monkeypatched one."""
import errno
import os
import subprocess

import pytest
from bag_fixtures import SOURCE, T0, topics, write_bag
from mcap.reader import make_reader
from rosbags.highlevel import AnyReader

from rl_bag import bag_cli, writer as recover_module
from rl_bag.launch import Recording
from rl_bag.mcap_file import seal
from rl_bag.metadata import BagMetadata
from rl_bag.reader import Bag
from rl_bag.writer import (BagCutShort, BagWriter, EXIT_BAG_CUT_SHORT, RESERVE_NAME, WriterOptions,
                           recover)


@pytest.fixture
def small_disk(tmp_path):
    """A directory on its own 4 MiB filesystem."""
    mount_point = tmp_path / 'disk'
    mount_point.mkdir()
    if os.geteuid() != 0:
        pytest.skip('mounting a small tmpfs needs root')
    done = subprocess.run(['mount', '-t', 'tmpfs', '-o', 'size=4m', 'tmpfs', str(mount_point)],
                          capture_output=True, text=True)
    if done.returncode != 0:
        pytest.skip(f'mount -t tmpfs is not permitted here: {done.stderr.strip()}')
    try:
        yield mount_point
    finally:
        subprocess.run(['umount', '-l', str(mount_point)], check=False)


def state(i: int) -> bytes:
    """A message zstd cannot shrink much, so the disk fills within a few hundred."""
    return os.urandom(8 * 1024) + i.to_bytes(4, 'little')


def fill(bag_dir, options=None):
    """Records one latched description and states until the disk is full; returns (the
    messages given in order, how many of them a successful flush had put on disk, the
    BagCutShort raised)."""
    writer = BagWriter(str(bag_dir), options)
    for topic in topics():
        writer.add_topic(topic, SOURCE.get(topic.type))
    writer.add_metadata('rl_bag.run', {'git_commit': 'abc'})
    given = [b'description']
    writer.write('/run/description', given[0], T0, T0, 1)
    flushed = 0
    with pytest.raises(BagCutShort) as cut:
        for i in range(100_000):
            given.append(state(i))
            writer.write('/run/state', given[-1], T0 + (i + 1) * 1000, T0, i + 1)
            if i % 10 == 9:
                writer.flush()
                flushed = len(given)
    assert writer.closed
    with pytest.raises(BagCutShort):
        writer.write('/run/state', b'late', T0, T0, 0)   # a closed bag refuses, once more
    return given, flushed, cut.value


def read_everywhere(bag_dir, path) -> list[bytes]:
    """The bag's messages, the same through rosbags and the mcap seeking reader (summary and
    chunk index), which neither reads without a footer."""
    with AnyReader([bag_dir]) as reader:
        through_rosbags = [bytes(raw) for _, _, raw in reader.messages()]
    with open(path, 'rb') as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        assert summary is not None and summary.chunk_indexes
        seeking = [m.data for _, _, m in reader.iter_messages(log_time_order=False)]
        assert summary.statistics.message_count == len(seeking)
        assert {m.name for m in reader.iter_metadata()} >= {'rl_bag.run', 'rosbag2'}
    assert seeking == through_rosbags
    return seeking


def test_a_bag_cut_by_a_full_disk_is_closed_readable_with_every_message_up_to_the_cut(
        small_disk):
    bag_dir = small_disk / 'run'
    given, flushed, cut = fill(bag_dir)
    assert 'No space left on device' in str(cut) and 'closed the bag' in str(cut)
    assert '\n' not in str(cut)
    kept = read_everywhere(bag_dir, bag_dir / 'run_0.mcap')
    # Every message a flush had put on disk, in order, and nothing that was not given.
    assert len(kept) >= flushed > 100 and kept == given[:len(kept)]
    assert f'{len(kept)} messages kept' in str(cut)
    assert f'the {len(given) - len(kept)} received since' in str(cut)
    metadata = BagMetadata.read(str(bag_dir))
    assert metadata.message_count == len(kept)
    assert {t.name: t.message_count for t in metadata.topics} == \
        {'/run/description': 1, '/run/state': len(kept) - 1}
    assert sorted(os.listdir(bag_dir)) == ['metadata.yaml', 'run_0.mcap']  # reserve freed
    assert recover(str(bag_dir)) == ['run_0.mcap: closed properly, left as it is']


def test_a_split_bag_cut_by_a_full_disk_keeps_its_closed_files(small_disk):
    bag_dir = small_disk / 'split'
    given, flushed, cut = fill(bag_dir, WriterOptions(max_file_size=512 * 1024))
    files = BagMetadata.read(str(bag_dir)).relative_file_paths
    assert len(files) > 2
    with AnyReader([bag_dir]) as reader:
        kept = [bytes(raw) for _, _, raw in reader.messages()]
    seeking = []
    for name in files:
        with open(bag_dir / name, 'rb') as f:
            seeking += [m.data for _, _, m in make_reader(f).iter_messages(log_time_order=False)]
    assert seeking == kept and len(kept) >= flushed and kept == given[:len(kept)]
    assert f'{len(kept)} messages kept in {len(files)} file(s)' in str(cut)


def test_a_bag_whose_summary_cannot_be_written_either_says_to_recover_it(tmp_path,
                                                                       monkeypatch):
    writer, sent = write_bag(tmp_path / 'run', n=60, close=False, flush_every=20)
    full = OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    def no_room(*args, **kwargs):
        raise full
    monkeypatch.setattr('rl_bag.writer.seal', no_room)
    monkeypatch.setattr(writer._file.writer, 'flush', no_room)
    with pytest.raises(BagCutShort, match='could not write its summary either.*run recover'):
        writer.flush()
    # Left as the writer's flushes made it: recover reads every message flushed.
    assert len(Bag(str(tmp_path / 'run')).read_all()) == 1 + 60


def test_seal_closes_a_file_cut_in_the_middle_of_a_chunk(tmp_path):
    writer, sent = write_bag(tmp_path / 'cut', n=230, close=False, flush_every=50)
    path = writer.current_file
    whole = os.path.getsize(path)
    writer.flush()                       # the next chunk, of which half reaches the disk
    data = open(path, 'rb').read()
    half = whole + 9 + int.from_bytes(data[whole + 1:whole + 9], 'little') // 2
    with open(path, 'wb') as f:
        f.write(data[:half])
    sealed = seal(path)
    assert (sealed.messages, sealed.kept_bytes, sealed.cut_bytes) == \
        (201, whole, half - whole)
    from rl_bag.reader import reindex
    reindex(str(tmp_path / 'cut'))
    assert read_everywhere(tmp_path / 'cut', path)[1:] == sent[:200]
    assert seal(path).messages == 201      # sealing a sealed file changes nothing read


def test_recover_on_a_full_disk_leaves_no_partial_file_and_the_bag_as_it_was(tmp_path,
                                                                           monkeypatch):
    writer, _ = write_bag(tmp_path / 'crashed', n=120, close=False, flush_every=50)
    bag_dir = tmp_path / 'crashed'
    os.remove(bag_dir / RESERVE_NAME)
    before = {name: (bag_dir / name).read_bytes() for name in os.listdir(bag_dir)}

    class FullDisk:
        """The copy's stream: the first write that would pass 4 KiB raises ENOSPC."""

        def __init__(self, stream):
            self.stream, self.size = stream, 0

        def write(self, data):
            self.size += len(data)
            if self.size > 4096:
                raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
            return self.stream.write(data)

        def __getattr__(self, name):
            return getattr(self.stream, name)

    copy = recover_module._Copy
    monkeypatch.setattr(recover_module, '_Copy',
                        lambda stream, source: copy(FullDisk(stream), source))
    assert bag_cli.main(['recover', str(bag_dir)]) == 1
    after = {name: (bag_dir / name).read_bytes() for name in os.listdir(bag_dir)}
    assert after == before          # no .recovering, no .damaged, the file untouched


def test_recover_on_a_real_full_disk_leaves_no_partial_file(small_disk, capsys):
    bag_dir = small_disk / 'crashed'
    writer, _ = write_bag(bag_dir, n=2000, close=False, flush_every=100)
    os.remove(bag_dir / RESERVE_NAME)
    with open(small_disk / 'filler', 'wb') as f:   # the rest of the disk
        with pytest.raises(OSError):
            while True:
                f.write(os.urandom(64 * 1024))
                f.flush()
    before = sorted(os.listdir(bag_dir))
    assert bag_cli.main(['recover', str(bag_dir)]) == 1
    assert sorted(os.listdir(bag_dir)) == before
    err = capsys.readouterr().err
    assert err.count('\n') == 1 and 'No space left on device' in err


def test_the_demo_says_why_the_recorder_ended_from_its_log():
    log = ('[INFO] [recorder]: recording to bags/x/\n'
           'recorder: bags/x: cannot write x_0.mcap (No space left on device); closed ...\n')
    assert Recording.why_ended(log) == \
        'bags/x: cannot write x_0.mcap (No space left on device); closed ...'
    assert Recording.why_ended('') == 'the recorder ended'


def test_the_recorder_says_in_one_line_that_its_bag_was_cut_short_and_exits_74(
        monkeypatch, capsys):
    def cut_short(*args, **kwargs):
        raise BagCutShort('bags/x: cannot write x_0.mcap (No space left on device); closed')
    monkeypatch.setattr(bag_cli, 'run_with_overrides', cut_short)
    assert bag_cli.main(['record']) == EXIT_BAG_CUT_SHORT == 74
    assert capsys.readouterr().err == \
        'recorder: bags/x: cannot write x_0.mcap (No space left on device); closed\n'


def test_a_metadata_yaml_a_full_disk_refuses_at_close_leaves_the_files_closed(tmp_path,
                                                                             monkeypatch):
    writer, sent = write_bag(tmp_path / 'run', n=30, close=False)

    def no_room(self, bag_dir):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
    monkeypatch.setattr(BagMetadata, 'write', no_room)
    with pytest.raises(BagCutShort, match='metadata.yaml could not be written.*run reindex'):
        writer.close()
    monkeypatch.undo()
    from rl_bag.reader import reindex
    reindex(str(tmp_path / 'run'))
    assert read_everywhere(tmp_path / 'run', tmp_path / 'run' / 'run_0.mcap')[1:] == sent
