"""Reading an MCAP file record by record with every CRC checked (chunks, data section, summary),
and closing one whose writer never did. No ROS.

:func:`scan` walks the data section once (the fast path of the analyser: a message costs one
``struct`` unpack and a slice), validates each chunk's ``uncompressed_crc``, the data-section CRC
of ``DataEnd`` and the footer's summary CRC (a CRC of 0 means "not computed" and is skipped, as
the MCAP specification says; old bags and rosbag2's default chunks have none). Damage is
collected, not raised: each :class:`Damage` names the byte offset, what is wrong and the log-time
range it costs, and the walk resumes at the next chunk listed in the summary when the summary is
intact. A file without a footer (its writer was killed, or it was cut) is read up to its last
intact record and marked ``closed=False``.

:func:`close_in_place` appends ``DataEnd``, a summary rebuilt from the intact chunks and the
footer to such a file, after cutting off a partly written record (what ``bag-recover`` and a
writer that hit a full disk do). The records are serialised by the ``mcap`` package's own record
classes, with the CRCs its writer computes.
"""
from __future__ import annotations

import os
import struct
import zlib
from dataclasses import dataclass, field
from io import BytesIO
from pathlib import Path

from mcap.data_stream import ReadDataStream, RecordBuilder
from mcap.opcode import Opcode
from mcap.records import Channel, ChunkIndex, DataEnd, MetadataIndex, Schema, Statistics

from quad_psmc.io.mcap_writer import summary_and_footer

MAGIC = b'\x89MCAP0\r\n'
FOOTER_LEN = 1 + 8 + 20           # opcode, length, summary_start, summary_offset_start, summary_crc
_REC = struct.Struct('<BQ')
_MSG = struct.Struct('<HIQQ')     # channel_id, sequence, log_time, publish_time
_CHUNK = struct.Struct('<QQQI')   # message_start_time, message_end_time, uncompressed_size, uncompressed_crc
_U32 = struct.Struct('<I')
_U64 = struct.Struct('<Q')
_FOOTER = struct.Struct('<QQI')


class McapError(RuntimeError):
    """The file is not an MCAP file at all (nothing in it can be read)."""


@dataclass
class Damage:
    offset: int
    what: str
    start_ns: int | None = None    # log-time range of the messages it costs (None: unknown)
    end_ns: int | None = None
    lost: bool = True              # False: only an index or the summary is damaged, no message lost


@dataclass
class ChunkEntry:
    offset: int
    length: int                    # the whole chunk record, header included
    start_ns: int
    end_ns: int
    messages: int = 0
    index_offsets: dict = field(default_factory=dict)   # channel id -> offset of its MessageIndex
    index_end: int = 0             # end of the MessageIndex records that follow the chunk
    compression: str = ''
    compressed_size: int = 0
    uncompressed_size: int = 0


@dataclass
class McapScan:
    path: Path
    size: int
    closed: bool = False           # footer and magic at the end
    truncated: str | None = None   # why the file is not closed (None: it is)
    profile: str = ''
    library: str = ''
    schemas: dict = field(default_factory=dict)    # id -> Schema
    channels: dict = field(default_factory=dict)   # id -> Channel
    collected: dict = field(default_factory=dict)  # channel id -> [raw message bytes]
    ordered: list | None = None                    # [(log_time, channel id, raw)] in file order
    counts: dict = field(default_factory=dict)     # channel id -> intact messages
    chunks: list = field(default_factory=list)     # intact ChunkEntry, in file order
    damage: list = field(default_factory=list)
    intact_end: int = 8            # end of the intact prefix of the data section
    data_end_offset: int | None = None
    metadata_records: list = field(default_factory=list)   # (offset, length, name)
    start_ns: int | None = None    # log-time range of the intact messages
    end_ns: int | None = None
    summary_chunks: list = field(default_factory=list)   # ChunkIndex of a trusted summary
    data_crc: int = 0              # CRC of the data section (set by close_in_place)

    def topic_of(self, cid: int) -> str:
        ch = self.channels.get(cid)
        return ch.topic if ch else f'<channel {cid}>'

    def type_of(self, cid: int) -> str:
        ch = self.channels.get(cid)
        sc = self.schemas.get(ch.schema_id) if ch else None
        return sc.name if sc else ''

    @property
    def lost(self) -> list:
        return [d for d in self.damage if d.lost]


def _stream(body) -> ReadDataStream:
    return ReadDataStream(BytesIO(bytes(body)))


def _decompress(compression: str, data, size: int):
    if compression == '':
        return data
    if compression == 'zstd':
        import zstandard
        return zstandard.ZstdDecompressor().decompress(bytes(data), max_output_size=size)
    if compression == 'lz4':
        import lz4.frame
        return lz4.frame.decompress(bytes(data))
    raise ValueError(f"unsupported chunk compression '{compression}'")


class _Walker:
    """One pass over a file's records; see :func:`scan`."""

    def __init__(self, path: Path, buf, want, ordered: bool):
        self.buf = buf
        self.want = want
        self.s = McapScan(path, len(buf), ordered=[] if ordered else None)

    # -- records inside and outside chunks ------------------------------------------------------
    def _define(self, op, body):
        s = self.s
        if op == Opcode.SCHEMA:
            sc = Schema.read(_stream(body))
            s.schemas[sc.id] = sc
        elif op == Opcode.CHANNEL:
            ch = Channel.read(_stream(body))
            s.channels[ch.id] = ch
            if self.want is None or self.want(ch.topic):
                s.collected.setdefault(ch.id, [])

    def records(self, buf, off: int, end: int) -> tuple[int, int, int | None, int | None]:
        """Schemas, channels and messages in ``buf[off:end]``. Returns (messages, end offset
        reached, smallest and largest log time); stops early at a broken record."""
        unpack, unpack_msg = _REC.unpack_from, _MSG.unpack_from
        collected, counts, ordered = self.s.collected, self.s.counts, self.s.ordered
        n, t_min, t_max = 0, None, None
        while off < end:
            if off + 9 > end:
                break
            op, length = unpack(buf, off)
            body = off + 9
            nxt = body + length
            if nxt > end:
                break
            if op == 0x05:
                if length < 22:
                    break
                cid, _, log_time, _ = unpack_msg(buf, body)
                lst = collected.get(cid)
                if lst is not None:
                    lst.append(buf[body + 22:nxt])
                if ordered is not None:
                    ordered.append((log_time, cid, buf[body + 22:nxt]))
                counts[cid] = counts.get(cid, 0) + 1
                if t_min is None or log_time < t_min:
                    t_min = log_time
                if t_max is None or log_time > t_max:
                    t_max = log_time
                n += 1
            elif op in (Opcode.SCHEMA, Opcode.CHANNEL):
                try:
                    self._define(op, buf[body:nxt])
                except Exception:  # noqa: BLE001 - a damaged definition is a broken record
                    break
            off = nxt
        return n, off, t_min, t_max

    def _times(self, t_min, t_max):
        s = self.s
        if t_min is not None:
            s.start_ns = t_min if s.start_ns is None else min(s.start_ns, t_min)
            s.end_ns = t_max if s.end_ns is None else max(s.end_ns, t_max)

    # -- chunks ------------------------------------------------------------------------------------
    def chunk(self, off: int, length: int) -> Damage | None:
        """Read the chunk record at ``off``; its messages count only if all of them are intact."""
        buf, s = self.buf, self.s
        body = off + 9
        end = body + length
        try:
            t0, t1, usize, crc = _CHUNK.unpack_from(buf, body)
            (clen,) = _U32.unpack_from(buf, body + 28)
            comp = bytes(buf[body + 32:body + 32 + clen]).decode()
            (rlen,) = _U64.unpack_from(buf, body + 32 + clen)
            rec = body + 40 + clen
            if rec + rlen > end:
                raise ValueError(f'records ({rlen} bytes) beyond the chunk\'s end')
            data = _decompress(comp, buf[rec:rec + rlen], usize)
        except (struct.error, ValueError, UnicodeDecodeError, RuntimeError) as exc:
            return self._chunk_damage(off, f'corrupt chunk header ({exc})')
        except Exception as exc:  # noqa: BLE001 - zstd/lz4 raise their own error types
            return self._chunk_damage(off, f'chunk does not decompress ({type(exc).__name__})')
        if crc and zlib.crc32(data) != crc:
            return self._chunk_damage(off, 'chunk CRC mismatch', t0, t1)
        if len(data) != usize:
            return self._chunk_damage(off, f'chunk holds {len(data)} bytes, its header says {usize}', t0, t1)
        # messages go into the results only once the whole chunk has been walked intact
        saved = ({k: len(v) for k, v in s.collected.items()}, dict(s.counts),
                 len(s.ordered) if s.ordered is not None else 0)
        n, stop, _, _ = self.records(data, 0, len(data))
        if stop != len(data):
            for k, v in s.collected.items():
                del v[saved[0].get(k, 0):]
            s.counts.clear()
            s.counts.update(saved[1])
            if s.ordered is not None:
                del s.ordered[saved[2]:]
            return self._chunk_damage(off, f'corrupt record at byte {stop} of the chunk\'s records', t0, t1)
        s.chunks.append(ChunkEntry(off, 9 + length, t0, t1, n, {}, end, comp, rlen, usize))
        if n:
            self._times(t0, t1)
        return None

    def _chunk_damage(self, off, what, t0=None, t1=None) -> Damage:
        idx = next((c for c in self.s.summary_chunks if c.chunk_start_offset == off), None)
        if idx is not None:   # the summary's copy of the times is CRC-protected
            t0, t1 = idx.message_start_time, idx.message_end_time
        return Damage(off, what, t0, t1)

    # -- footer, summary ---------------------------------------------------------------------------
    def footer(self) -> int | None:
        """Check the footer and the summary CRC; returns the trusted summary's start, if any."""
        buf, s = self.buf, self.s
        f = s.size - 8 - FOOTER_LEN
        if (f < 8 or bytes(buf[-8:]) != MAGIC or buf[f] != Opcode.FOOTER
                or _U64.unpack_from(buf, f + 1)[0] != 20):
            s.truncated = (f'truncated MCAP: no footer magic at the end ({s.size} bytes; the file was cut or its '
                           'writer never closed it)')
            return None
        s.closed = True
        summary_start, _, crc = _FOOTER.unpack_from(buf, f + 9)
        if crc and zlib.crc32(buf[summary_start:f + 9 + 16] if 8 <= summary_start <= f else b'') != crc:
            s.damage.append(Damage(f, 'summary CRC mismatch (the index at the end of the file)', lost=False))
            return None
        if not 8 <= summary_start <= f:
            return None
        off = summary_start
        try:
            while off + 9 <= f:
                op, length = _REC.unpack_from(buf, off)
                if off + 9 + length > f:
                    break
                if op == Opcode.CHUNK_INDEX:
                    s.summary_chunks.append(ChunkIndex.read(_stream(buf[off + 9:off + 9 + length])))
                off += 9 + length
        except Exception:  # noqa: BLE001 - a summary without CRC that does not parse: not trusted
            s.summary_chunks.clear()
            s.damage.append(Damage(off, 'corrupt summary (the index at the end of the file)', lost=False))
            return None
        return summary_start

    # -- the data section --------------------------------------------------------------------------
    def walk(self, summary_start: int | None) -> None:
        buf, s = self.buf, self.s
        limit = summary_start or (s.size - 8 - FOOTER_LEN if s.closed else s.size)
        off, clean = 8, True
        while off < limit:
            problem = self._check(off, limit)
            if problem == 'tail':
                break                            # the record its writer was writing when it stopped
            if problem:
                off = self._resync(off, f'corrupt MCAP: {problem}')
                clean = False
                if off is None:
                    return
                continue
            op, length = _REC.unpack_from(buf, off)
            nxt = off + 9 + length
            if op == Opcode.CHUNK:
                d = self.chunk(off, length)
                if d is not None:
                    s.damage.append(d)
                    clean = False
            elif op == Opcode.MESSAGE_INDEX:
                c = s.chunks[-1] if s.chunks else None
                if c is not None and c.index_end == off and length >= 2:
                    c.index_offsets[int.from_bytes(buf[off + 9:off + 11], 'little')] = off
                    c.index_end = nxt
            elif op == Opcode.DATA_END:
                s.data_end_offset = off
                (crc,) = _U32.unpack_from(buf, off + 9) if length >= 4 else (0,)
                if crc and clean and zlib.crc32(buf[:off]) != crc:
                    s.damage.append(Damage(off, 'data section CRC mismatch outside the messages (a chunk header or '
                                                'an index)', lost=False))
                return
            elif op == Opcode.FOOTER:
                return
            elif op in (Opcode.SCHEMA, Opcode.CHANNEL, Opcode.MESSAGE):
                _, stop, t0, t1 = self.records(buf, off, nxt)
                self._times(t0, t1)
                if stop != nxt:
                    s.damage.append(Damage(off, f'corrupt MCAP: broken record (opcode 0x{op:02x})', t0, t1))
                    clean = False
            elif op in (Opcode.METADATA, Opcode.HEADER):
                self._info(op, off, nxt)
            off = nxt
            if clean:
                s.intact_end = off

    def _info(self, op, off: int, nxt: int) -> None:
        s = self.s
        try:
            st = _stream(self.buf[off + 9:nxt])
            if op == Opcode.METADATA:
                s.metadata_records.append((off, nxt - off, st.read_prefixed_string()))
            else:
                s.profile, s.library = st.read_prefixed_string(), st.read_prefixed_string()
        except Exception:  # noqa: BLE001 - not worth failing a read for
            pass

    def _check(self, off: int, limit: int) -> str | None:
        """None if a whole, known record starts at ``off``; 'tail' for the partly written last
        record of an unclosed file; else what is wrong."""
        if off + 9 > limit:
            return 'tail' if not self.s.closed else f'record header cut ({limit - off} bytes left)'
        op, length = _REC.unpack_from(self.buf, off)
        if not (0x01 <= op <= 0x0F or op >= 0x80):
            return f'unknown record opcode 0x{op:02x}'
        if off + 9 + length > limit:
            return 'tail' if not self.s.closed else f'record (opcode 0x{op:02x}) claims {length} bytes beyond its end'
        return None

    def _resync(self, off: int, what: str) -> int | None:
        """After a broken record: the next chunk the (trusted) summary lists, with the damage."""
        s = self.s
        later = sorted((c for c in s.summary_chunks if c.chunk_start_offset > off), key=lambda c: c.chunk_start_offset)
        hit = [c for c in s.summary_chunks if c.chunk_start_offset <= off < c.chunk_start_offset + c.chunk_length]
        if later:
            nxt = later[0].chunk_start_offset
            lost = hit + [c for c in s.summary_chunks if off < c.chunk_start_offset < nxt]
            t0 = min((c.message_start_time for c in lost), default=None)
            t1 = max((c.message_end_time for c in lost), default=None)
            s.damage.append(Damage(off, what, t0, t1, lost=bool(lost)))
            return nxt
        t0 = hit[0].message_start_time if hit else s.end_ns
        s.damage.append(Damage(off, what, t0, None))
        return None


def scan(path, want=None, ordered: bool = False) -> McapScan:
    """Walk the MCAP file at ``path``. ``want(topic)`` selects the channels whose raw messages are
    collected (``McapScan.collected``; None: all); ``ordered`` also keeps every message as
    (log_time, channel id, raw) in file order. Raises McapError if the file is no MCAP file."""
    path = Path(path)
    try:
        buf = memoryview(path.read_bytes())
    except OSError as exc:
        raise McapError(f'cannot be read ({exc.strerror})') from None
    if len(buf) == 0:
        raise McapError('empty file (0 bytes)')
    if bytes(buf[:8]) != MAGIC:
        raise McapError(f'not an MCAP file (bad magic at the start: {bytes(buf[:8]).hex()}; {len(buf)} bytes)')
    w = _Walker(path, buf, want, ordered)
    w.walk(w.footer())
    return w.s


def fmt_range(start_ns, end_ns) -> str:
    """'12.30-12.80 s' of log times (simulation seconds in our bags)."""
    a = f'{start_ns / 1e9:.2f}' if start_ns is not None else '?'
    b = f'{end_ns / 1e9:.2f}' if end_ns is not None else 'the end'
    return f'{a}-{b} s'


def describe(d: Damage) -> str:
    if not d.lost:
        return f'{d.what} at byte {d.offset}; no message lost'
    if d.start_ns is None and d.end_ns is None:
        return f'{d.what} at byte {d.offset}: messages lost (time range unknown)'
    return f'{d.what} at byte {d.offset}: {fmt_range(d.start_ns, d.end_ns)} lost'


# --- closing an unclosed file ---------------------------------------------------------------------
def repairable(s: McapScan) -> str | None:
    """Why ``close_in_place`` must not touch this file (None: it may)."""
    bad = [d for d in s.damage if not d.what.startswith(('summary CRC mismatch', 'corrupt summary'))]
    if bad:
        return (f'{describe(bad[0])}: the damage is inside the data, which a new summary would hide '
                '(analyze --salvage reads the intact part)')
    return None


def summary_bytes(s: McapScan, data_start: int) -> bytes:
    """DataEnd... footer, magic for the data section ``[0, data_start)`` of ``s`` (CRCs as the mcap
    writer computes them; ``data_crc`` must already be in ``s.data_crc``)."""
    rb = RecordBuilder()
    DataEnd(s.data_crc).write(rb)
    data_end = rb.end()
    counts = {cid: n for cid, n in s.counts.items() if cid in s.channels}
    stats = Statistics(
        message_count=sum(counts.values()), schema_count=len(s.schemas), channel_count=len(s.channels),
        attachment_count=0, metadata_count=len(s.metadata_records), chunk_count=len(s.chunks),
        message_start_time=s.start_ns or 0, message_end_time=s.end_ns or 0, channel_message_counts=counts)
    chunks = [ChunkIndex(
        message_start_time=c.start_ns, message_end_time=c.end_ns, chunk_start_offset=c.offset,
        chunk_length=c.length, message_index_offsets=dict(c.index_offsets),
        message_index_length=max(0, c.index_end - c.offset - c.length), compression=c.compression,
        compressed_size=c.compressed_size, uncompressed_size=c.uncompressed_size) for c in s.chunks]
    metadata = [MetadataIndex(offset=o, length=n, name=name) for o, n, name in s.metadata_records]
    summary, footer = summary_and_footer(data_start + len(data_end), s.schemas.values(), s.channels.values(),
                                         stats, chunks, metadata)
    return bytes(data_end) + summary + footer + MAGIC


def close_in_place(path) -> McapScan:
    """Close an MCAP file whose writer never did: cut a partly written record off its end, then
    append DataEnd, a summary of the intact chunks and the footer. A closed file whose summary is
    damaged gets a new one. Returns the scan (counts, chunks, times) the new summary describes.
    Raises McapError if the file is no MCAP file or its data is damaged (see :func:`repairable`)."""
    path = Path(path)
    s = scan(path, want=lambda topic: False)
    if s.closed and not s.damage:
        return s
    why = repairable(s)
    if why:
        raise McapError(why)
    cut = s.data_end_offset if s.data_end_offset is not None else s.intact_end
    with path.open('r+b') as f:
        crc = 0
        f.seek(0)
        left = cut
        while left > 0:
            block = f.read(min(left, 1 << 22))
            if not block:
                break
            crc = zlib.crc32(block, crc)
            left -= len(block)
        s.data_crc = crc
        tail = summary_bytes(s, cut)
        f.truncate(cut)
        f.seek(cut)
        f.write(tail)
        f.flush()
        os.fsync(f.fileno())
    return s
