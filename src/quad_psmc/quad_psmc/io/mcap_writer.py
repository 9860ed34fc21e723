"""A chunked MCAP writer with a fast message path, byte for byte what ``mcap.writer.Writer``
writes for the calls the bag writer makes. No ROS.

The official writer builds every message record through several Python calls (a record object,
a record builder, eight ``struct.pack`` calls): 4.9 us of CPU per message here. Here a message is
one ``struct.pack`` of its 31-byte record header, appended to the open chunk with its data, and
one entry in the chunk's message index: 1.8 us (``tools/benchmark_mcap_writer.py``). Every other
record (header, schema, channel, chunk, message index, metadata, the summary) is the ``mcap``
package's own record class, written as its writer writes it, in the same order, with the same
CRCs. ``test_mcap_writer.py`` plays the same calls through both writers, with each compression,
and compares the files and every write.

The writer is made with the options the bag writer always used: chunks cut only by ``flush``
(never by size), every index, schemas and channels repeated in the summary, statistics, summary
offsets, CRCs on chunks, the data section and the summary.
"""
from __future__ import annotations

import struct
import zlib
from collections import defaultdict

from mcap.data_stream import RecordBuilder
from mcap.opcode import Opcode
from mcap.records import (Channel, Chunk, ChunkIndex, DataEnd, Footer, Header, Metadata, MetadataIndex,
                          MessageIndex, Schema, Statistics, SummaryOffset)

MAGIC = struct.pack('<8B', 137, 77, 67, 65, 80, 48, 13, 10)
COMPRESSIONS = ('none', 'zstd', 'lz4')

_MESSAGE_HEAD = struct.Struct('<BQHIQQ')   # opcode, length, channel id, sequence, log time, publish time
_MESSAGE_FIXED = 2 + 4 + 8 + 8              # the record's length without its data


def nbytes(data) -> int:
    """The size in bytes of a message's buffer (``len`` of an array of wider items counts items)."""
    return len(data) if isinstance(data, (bytes, bytearray)) else memoryview(data).nbytes


def _compressor(name: str):
    if name == 'zstd':
        import zstandard   # only for zstd chunks
        return 'zstd', zstandard.compress
    if name == 'lz4':
        import lz4.frame   # only for lz4 chunks
        return 'lz4', lz4.frame.compress
    if name == 'none':
        return '', None
    raise ValueError(f"compression must be one of {', '.join(COMPRESSIONS)}, got '{name}'")


class McapWriter:
    """Write an MCAP file to ``stream`` (an object with ``write(bytes)`` and ``tell()``).

    Parameters
    ----------
    stream
        Where the bytes go (``write``, ``tell``, optionally ``flush``); each ``write`` is one
        complete piece (a record group, a chunk, its message indexes), as the official writer's.
    compression : {'none', 'zstd', 'lz4'}
        Chunk compression.
    """

    def __init__(self, stream, compression: str = 'none'):
        self.stream = stream
        self._compression, self._compress = _compressor(compression)
        self._records = RecordBuilder()          # records outside chunks, until the next write
        self._chunk = bytearray()                # the open chunk's records
        self._chunk_records = RecordBuilder()    # a schema or channel record, on its way into it
        self._indices: dict[int, list] = {}      # channel id -> [(log time, offset in the chunk)]
        self._schemas: dict[int, Schema] = {}
        self._channels: dict[int, Channel] = {}
        self._chunk_indices: list[ChunkIndex] = []
        self._metadata_indices: list[MetadataIndex] = []
        self._stats = Statistics(attachment_count=0, channel_count=0, channel_message_counts=defaultdict(int),
                                 chunk_count=0, message_count=0, metadata_count=0, message_start_time=0,
                                 message_end_time=0, schema_count=0)
        self._data_crc = 0

    # -- the data section -------------------------------------------------------------------------
    def _write_records(self) -> None:
        data = self._records.end()
        self._data_crc = zlib.crc32(data, self._data_crc)
        self.stream.write(data)

    def _into_chunk(self, record) -> None:
        record.write(self._chunk_records)
        self._chunk += self._chunk_records.end()

    def start(self, profile: str, library: str) -> None:
        """The magic and the header record."""
        self.stream.write(MAGIC)
        self._data_crc = zlib.crc32(MAGIC, self._data_crc)
        Header(profile, library).write(self._records)
        self._write_records()

    def register_schema(self, name: str, encoding: str, data: bytes) -> int:
        """A schema (in the open chunk, and the summary); its id (1, 2, ...)."""
        sid = len(self._schemas) + 1
        schema = Schema(id=sid, data=data, encoding=encoding, name=name)
        self._schemas[sid] = schema
        self._stats.schema_count += 1
        self._into_chunk(schema)
        return sid

    def register_channel(self, topic: str, message_encoding: str, schema_id: int, metadata: dict) -> int:
        """A channel (in the open chunk, and the summary); its id (1, 2, ...)."""
        cid = len(self._channels) + 1
        channel = Channel(id=cid, topic=topic, message_encoding=message_encoding, schema_id=schema_id,
                          metadata=metadata)
        self._channels[cid] = channel
        self._stats.channel_count += 1
        self._into_chunk(channel)
        return cid

    def add_message(self, channel_id: int, log_time: int, data, publish_time: int) -> None:
        """One message record (sequence 0) into the open chunk."""
        stats = self._stats
        stats.channel_message_counts[channel_id] += 1
        stats.message_count += 1
        chunk = self._chunk
        index = self._indices.get(channel_id)
        if index is None:
            index = self._indices[channel_id] = []
        index.append((log_time, len(chunk)))
        size = _MESSAGE_FIXED + nbytes(data)
        chunk += _MESSAGE_HEAD.pack(Opcode.MESSAGE, size, channel_id, 0, log_time, publish_time)
        chunk += data

    def flush(self) -> None:
        """Close the open chunk (none is written without a message), write it out and flush the
        stream (where it has ``flush``)."""
        self._finish_chunk()
        self._write_records()
        if hasattr(self.stream, 'flush'):
            self.stream.flush()

    def _finish_chunk(self) -> None:
        if not self._indices:   # no message in the open chunk
            return
        self._stats.chunk_count += 1
        # the chunk's time range from its index (every message is in one), as the official
        # writer keeps it message by message
        times = [t for entries in self._indices.values() for t, _ in entries]
        first, last = min(times), max(times)
        body = bytes(self._chunk)
        packed = self._compress(body) if self._compress is not None else body
        chunk = Chunk(compression=self._compression, data=packed, message_start_time=first,
                      message_end_time=last, uncompressed_crc=zlib.crc32(body),
                      uncompressed_size=len(body))
        self._write_records()
        offset = self.stream.tell()
        chunk.write(self._records)
        index = ChunkIndex(message_start_time=first, message_end_time=last,
                           chunk_start_offset=offset, chunk_length=self._records.count, message_index_offsets={},
                           message_index_length=0, compression=self._compression, compressed_size=len(packed),
                           uncompressed_size=len(body))
        self._write_records()
        indices_start = self.stream.tell()
        for cid, entries in self._indices.items():
            index.message_index_offsets[cid] = indices_start + self._records.count
            MessageIndex(channel_id=cid, records=entries).write(self._records)
        index.message_index_length = self._records.count
        self._write_records()
        self._chunk_indices.append(index)
        self._chunk = bytearray()
        self._indices = {}

    def add_metadata(self, name: str, data: dict) -> None:
        """A metadata record (outside chunks, indexed in the summary)."""
        self._write_records()
        offset = self.stream.tell()
        self._stats.metadata_count += 1
        Metadata(name=name, metadata=data).write(self._records)
        self._metadata_indices.append(MetadataIndex(offset=offset, length=self._records.count, name=name))
        self._write_records()

    # -- the summary ------------------------------------------------------------------------------
    def finish(self) -> None:
        """The last chunk, the data end, the summary, the footer and the closing magic."""
        self._finish_chunk()
        DataEnd(self._data_crc).write(self._records)
        self._write_records()
        if self._chunk_indices:   # the file's time range: its chunks' (0 and 0 without a message)
            self._stats.message_start_time = min(c.message_start_time for c in self._chunk_indices)
            self._stats.message_end_time = max(c.message_end_time for c in self._chunk_indices)
        summary, footer = summary_and_footer(self.stream.tell(), self._schemas.values(), self._channels.values(),
                                             self._stats, self._chunk_indices, self._metadata_indices)
        self.stream.write(summary)
        self._records.write(footer)
        self._write_records()
        self.stream.write(MAGIC)


def summary_and_footer(start: int, schemas, channels, statistics, chunk_indices, metadata_indices):
    """The summary section of an MCAP file and its footer record, as the official writer makes
    them: each group (schemas, channels, statistics, chunk indexes, an empty attachment-index
    group, metadata indexes) with its summary offset record, and the footer's summary CRC.

    Parameters
    ----------
    start : int
        The file offset where the summary begins (just after the DataEnd record).
    schemas, channels, statistics, chunk_indices, metadata_indices
        The ``mcap.records`` objects of each group (``statistics``: one ``Statistics``).

    Returns
    -------
    (bytes, bytes)
        The summary (with its summary offsets) and the footer record.
    """
    summary = RecordBuilder()
    offsets = []

    def group(opcode, records):
        first = summary.count
        for r in records:
            r.write(summary)
        offsets.append(SummaryOffset(group_opcode=opcode, group_start=start + first,
                                     group_length=summary.count - first))

    group(Opcode.SCHEMA, schemas)
    group(Opcode.CHANNEL, channels)
    group(Opcode.STATISTICS, [statistics])
    group(Opcode.CHUNK_INDEX, chunk_indices)
    group(Opcode.ATTACHMENT_INDEX, [])
    group(Opcode.METADATA_INDEX, metadata_indices)
    offset_start = start + summary.count
    for o in offsets:
        o.write(summary)
    data = summary.end()
    summary_start = 0 if not data else start
    crc = zlib.crc32(struct.pack('<BQQQ', Opcode.FOOTER, 8 + 8 + 4, summary_start, offset_start), zlib.crc32(data))
    footer = RecordBuilder()
    Footer(summary_start=summary_start, summary_offset_start=offset_start, summary_crc=crc).write(footer)
    return data, footer.end()
