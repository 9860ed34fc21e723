"""The bag's MCAP writer writes byte for byte what the official ``mcap`` writer writes."""
import array
import io
import random

import pytest
from mcap.reader import make_reader
from mcap.writer import CompressionType, Writer

from quad_psmc.io import mcap_scan
from quad_psmc.io.bag_writer import compression_available
from quad_psmc.io.mcap_writer import McapWriter

LIB = 'quad_psmc recorder (mcap-python)'


class _Stream(io.BytesIO):
    """What the bag writer hands both writers: write and tell, each write kept apart."""

    def __init__(self):
        super().__init__()
        self.writes = []

    def write(self, data):
        self.writes.append(bytes(data))
        return super().write(data)

    def flush(self):
        self.writes.append('flush')


def _calls(seed: int):
    """A random sequence of the calls the bag writer makes: schemas and channels (some
    registered in the middle of the run, some schemas used by two channels), messages with
    log times that sometimes repeat, flushes (some of an empty chunk) and one metadata record."""
    rng = random.Random(seed)
    calls = [('schema', 'geometry_msgs/msg/PoseStamped', 'ros2msg', b'std_msgs/Header header\n'),
             ('schema', 'unknown/msg/T', '', b''),
             ('channel', '/quad/pose', 'cdr', 1, {'offered_qos_profiles': '- history: keep_last', 'k': 'v'}),
             ('channel', '/quad/twist', 'cdr', 1, {}),
             ('flush',)]                     # a chunk with no message is not written
    t = 0
    for i in range(rng.randint(200, 400)):
        if i == 50:
            calls += [('schema', 'std_msgs/msg/String', 'ros2msg', b'string data\n'),
                      ('channel', '/sil/x', 'cdr', 3, {'a': 'b'})]
        t = max(0, t + rng.choice([0, 0, 10_000_000, 3, -5_000_000]))   # now and then earlier than the last
        cid = rng.randint(1, 3 if i >= 50 else 2)
        calls.append(('message', cid, t, rng.randbytes(rng.randint(0, 120)), max(0, t - rng.randint(0, 5))))
        if rng.random() < 0.05:
            calls.append(('flush',))
    calls += [('metadata', 'rosbag2', {'serialized_metadata': 'rosbag2_bagfile_information: {}'}), ('finish',)]
    return calls


def _play(calls, writer):
    for c in calls:
        kind, args = c[0], c[1:]
        if kind == 'schema':
            writer.register_schema(*args)
        elif kind == 'channel':
            writer.register_channel(*args)
        elif kind == 'message':
            writer.add_message(*args)
        elif kind == 'flush':
            writer.flush()
        elif kind == 'metadata':
            writer.add_metadata(*args)
        else:
            writer.finish()


@pytest.mark.parametrize('compression', ['none', 'zstd', 'lz4'])
@pytest.mark.parametrize('seed', [0, 1, 2])
def test_the_same_calls_give_the_same_bytes_in_the_same_writes(compression, seed):
    if not compression_available(compression):
        pytest.skip(f'{compression} is not installed')
    ours, theirs = _Stream(), _Stream()
    fast = McapWriter(ours, compression)
    fast.start(profile='ros2', library=LIB)
    comp = {'none': CompressionType.NONE, 'zstd': CompressionType.ZSTD, 'lz4': CompressionType.LZ4}[compression]
    official = Writer(theirs, chunk_size=1 << 62, compression=comp, enable_crcs=True, enable_data_crcs=True)
    official.start(profile='ros2', library=LIB)
    calls = _calls(seed)
    _play(calls, fast)
    _play(calls, official)
    assert ours.getvalue() == theirs.getvalue()
    # the same pieces and flushes: a killed recorder leaves the same bytes on disk at every write
    assert [w for w in ours.writes if w] == [w for w in theirs.writes if w]
    assert 'flush' in ours.writes
    # and the official reader gets every message back, in order, through the summary's indexes
    sent = [(c[1], c[2], c[3]) for c in calls if c[0] == 'message']
    got = [(ch.id, m.log_time, m.data) for _, ch, m in make_reader(io.BytesIO(ours.getvalue())).iter_messages()]
    assert sorted(got, key=lambda r: r[1]) == sorted(sent, key=lambda r: r[1])
    summary = make_reader(io.BytesIO(ours.getvalue())).get_summary()
    assert summary.statistics.message_count == len(sent)
    assert summary.statistics.chunk_count == len(summary.chunk_indexes) > 1


@pytest.mark.parametrize('kind', ['view', 'array'])
def test_a_message_given_as_a_buffer_of_wider_items_is_written_as_its_bytes(kind):
    ours, theirs = _Stream(), _Stream()
    raw = memoryview(bytes(range(16))).cast('I')     # 4 items of 4 bytes
    data = raw if kind == 'view' else array.array('I', raw.tolist())
    for w in (McapWriter(ours), Writer(theirs, chunk_size=1 << 62, compression=CompressionType.NONE,
                                       enable_crcs=True, enable_data_crcs=True)):
        w.start(profile='ros2', library=LIB)
        w.register_schema('s', '', b'')
        w.register_channel('/t', 'cdr', 1, {})
        w.add_message(1, 5, data, 5)
        w.finish()
    assert ours.getvalue() == theirs.getvalue()
    (msg,) = [m for _, _, m in make_reader(io.BytesIO(ours.getvalue())).iter_messages()]
    assert msg.data == bytes(range(16))


def test_a_file_without_messages_is_the_official_writers_too():
    ours, theirs = _Stream(), _Stream()
    for w in (McapWriter(ours), Writer(theirs, chunk_size=1 << 62, compression=CompressionType.NONE,
                                       enable_crcs=True, enable_data_crcs=True)):
        w.start(profile='ros2', library=LIB)
        w.register_schema('s', 'ros2msg', b'x')
        w.register_channel('/t', 'cdr', 1, {'k': 'v'})
        w.flush()
        w.add_metadata('rosbag2', {'serialized_metadata': ''})
        w.finish()
    assert ours.getvalue() == theirs.getvalue()
    summary = make_reader(io.BytesIO(ours.getvalue())).get_summary()
    assert summary.statistics.message_count == 0 and summary.chunk_indexes == []


def test_a_file_closed_after_a_crash_gets_the_summary_the_writer_would_have_written(tmp_path):
    """close_in_place (bag-recover) appends DataEnd, summary and footer to an unclosed file: the
    same bytes as the writer's own finish, empty attachment-index group included."""
    path = tmp_path / 'bag_0.mcap'
    with open(path, 'wb') as fh:
        fast = McapWriter(fh)
        fast.start(profile='ros2', library=LIB)
        _play([c for c in _calls(3) if c[0] not in ('metadata', 'finish')] + [('flush',)], fast)
        fh.flush()
        cut = fh.tell()
        fast.finish()
        fh.flush()
    whole = path.read_bytes()
    path.write_bytes(whole[:cut])          # the file as a killed recorder leaves it
    mcap_scan.close_in_place(path)
    assert path.read_bytes() == whole


def test_an_unknown_compression_is_refused():
    with pytest.raises(ValueError, match='compression must be one of none, zstd, lz4'):
        McapWriter(io.BytesIO(), 'gzip')
