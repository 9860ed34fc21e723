"""An MCAP check that does not use quad_psmc: the official ``mcap`` reader with CRC validation,
plus the summary CRC recomputed with zlib (the reader does not check it)."""
import struct
import zlib
from pathlib import Path

from mcap.reader import make_reader
from mcap.records import Channel, Chunk, DataEnd, Footer, Message, Schema
from mcap.stream_reader import StreamReader

MAGIC = b'\x89MCAP0\r\n'


def check_mcap(path) -> dict:
    """Read ``path`` twice with mcap's readers, CRCs validated (raises on a mismatch); assert every
    chunk, the data section and the summary carry a non-zero CRC and the summary CRC holds.
    Returns channels, schemas, messages [(topic, log_time, publish_time, data)] in file order and
    the chunk records."""
    path = Path(path)
    channels, schemas, messages, chunks = {}, {}, [], []
    with path.open('rb') as f:
        for r in StreamReader(f, validate_crcs=True).records:      # chunk and data-section CRCs
            if isinstance(r, Channel):
                channels[r.id] = r
            elif isinstance(r, Schema):
                schemas[r.id] = r
            elif isinstance(r, Message):
                messages.append((channels[r.channel_id].topic, r.log_time, r.publish_time, r.data))
    with path.open('rb') as f:
        recs = list(StreamReader(f, emit_chunks=True).records)
    chunks = [r for r in recs if isinstance(r, Chunk)]
    data_end = [r for r in recs if isinstance(r, DataEnd)]
    footer = [r for r in recs if isinstance(r, Footer)]
    assert chunks and all(c.uncompressed_crc != 0 for c in chunks), 'a chunk without CRC'
    assert len(data_end) == 1 and data_end[0].data_section_crc != 0, 'no data-section CRC'
    assert len(footer) == 1 and footer[0].summary_crc != 0, 'no summary CRC'
    raw = path.read_bytes()
    ft = footer[0]
    end = len(raw) - 8 - 29 + 1 + 8 + 16     # up to summary_offset_start (the CRC's own field excluded)
    assert raw[-8:] == MAGIC
    assert zlib.crc32(raw[ft.summary_start:end]) == ft.summary_crc, 'summary CRC mismatch'
    assert struct.unpack_from('<B', raw, len(raw) - 8 - 29)[0] == 0x02
    with path.open('rb') as f:
        reader = make_reader(f, validate_crcs=True)
        indexed = sum(1 for _ in reader.iter_messages(log_time_order=False))
        summary = reader.get_summary()
    assert indexed == len(messages) == summary.statistics.message_count
    return {'channels': channels, 'schemas': schemas, 'messages': messages, 'chunks': chunks,
            'header': next(r for r in recs if type(r).__name__ == 'Header')}


def log_times_never_decrease(messages) -> bool:
    times = [m[1] for m in messages]
    return all(b >= a for a, b in zip(times, times[1:]))
