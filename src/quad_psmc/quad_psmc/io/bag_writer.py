"""A rosbag2 bag as ``ros2 bag record`` (Jazzy, MCAP storage) writes it, safe against a killed
recorder and a full disk. No ROS.

One MCAP file per run (``bag_0.mcap``; split only by size, ``max_bag_size``, into ``bag_1.mcap``
... each time-ordered after the previous), written by :mod:`quad_psmc.io.mcap_writer`, byte for
byte what the official ``mcap`` writer writes, with a faster message path: chunked, CRCs on
every chunk, on the data section and on the summary, optional zstd or lz4 chunk compression,
profile ``ros2``, schemas ``ros2msg`` with their full definitions, channel metadata
``offered_qos_profiles`` and ``topic_type_hash``, a ``rosbag2`` metadata record per file and at
the end ``metadata.yaml`` version 9 (see :mod:`quad_psmc.io.rosbag2_meta`).

Time order: the log time of a message is its header stamp (simulation time). Messages that come
in ahead of others (trajectory and wind publish 50 steps ahead) wait in a small heap until every
``expected`` topic has passed their stamp, so log times never decrease in the file. A topic that
falls more than ``buffer_s`` behind no longer holds the others back; its late messages are logged
at the current log time (their header stamps are untouched) and counted in ``late``.

Crash safety: a chunk is written as soon as it spans ``flush_s`` of log time (or holds
``chunk_bytes``), straight to the file descriptor, so a recorder killed with SIGKILL loses only
the open chunk and the heap; the file is then unclosed (no summary) but every chunk in it is
intact: the analyser reads it, ``bag-recover`` closes it. ``durable_ns`` is the stamp up to which
every expected topic is on disk (what the recorder reports to the plant).

Write errors (a full disk): the writer stops, cuts the partly written chunk off, closes the file
(summary from the intact chunks) and writes ``metadata.yaml``, and ``error`` says what happened,
e.g. ``no space left on device while writing bag_0.mcap; bag holds 0.00-2.61 s``. The room for
that is held from the start: a hidden ``.reserve`` file in the bag, grown with the summary it
will have to make room for (about 128 bytes per chunk) and deleted before the file is closed.
"""
from __future__ import annotations

import errno
import heapq
import os
from pathlib import Path

from quad_psmc.io import bag_repair, mcap_scan, msgdefs
from quad_psmc.io.mcap_writer import McapWriter, nbytes
from quad_psmc.io.rosbag2_meta import FileInfo, TopicInfo, bag_metadata, qos_yaml, serialized_metadata

STORAGE = {'mcap': '.mcap', 'sqlite3': '.db3'}
COMPRESSION = ('none', 'zstd', 'lz4')
LIBRARY = 'quad_psmc recorder (mcap-python)'


def compression_available(name: str) -> bool:
    """Whether chunk compression ``name`` can be written with the installed packages."""
    if name == 'none':
        return True
    try:
        __import__({'zstd': 'zstandard', 'lz4': 'lz4.frame'}[name])
    except ImportError:
        return False
    return True


class _FdStream:
    """The file the mcap writer writes through: every write goes to the OS at once (no user-space
    buffer a SIGKILL could lose), and ``offset`` counts only bytes the OS accepted."""

    def __init__(self, path: Path):
        self.path = path
        self.fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644)
        self.offset = 0

    def write(self, data) -> int:
        mv = memoryview(data).cast('B')
        while mv:
            n = os.write(self.fd, mv)
            self.offset += n
            mv = mv[n:]
        return len(data)

    def tell(self) -> int:
        return self.offset

    def flush(self) -> None:
        pass

    def close(self) -> None:
        if self.fd is not None:
            os.close(self.fd)
            self.fd = None


class _Reserve:
    """Disk space held for closing the bag when the disk fills up (see the module docstring)."""

    def __init__(self, path: Path):
        self.path = path
        self.size = 0
        self.fd = os.open(path, os.O_WRONLY | os.O_CREAT, 0o644)

    def ensure(self, size: int) -> None:
        if self.fd is not None and size > self.size:
            try:
                os.posix_fallocate(self.fd, 0, size)
            except OSError as exc:
                if exc.errno in (errno.EOPNOTSUPP, errno.EINVAL):   # no fallocate here: write it
                    os.pwrite(self.fd, bytes(size - self.size), self.size)
                else:
                    raise
            self.size = size

    def release(self) -> None:
        if self.fd is not None:
            os.close(self.fd)
            self.fd = None
            try:
                self.path.unlink()
            except OSError:
                pass


class _McapFile:
    """One storage file of the bag."""

    def __init__(self, path: Path, compression: str, typestore):
        self.path = path
        self.stream = _FdStream(path)
        # chunks are cut by the BagWriter (by log time)
        self.writer = McapWriter(self.stream, compression)
        self.writer.start(profile='ros2', library=LIBRARY)
        self.typestore = typestore
        self.schemas: dict[str, int] = {}
        self.channels: dict[str, int] = {}
        self.counts: dict[str, int] = {}
        self.start_ns: int | None = None
        self.end_ns: int | None = None
        self.good = self.stream.offset     # end of the last complete write (header, chunk, ...)

    def channel(self, t: TopicInfo) -> int:
        if t.type not in self.schemas:
            try:
                text, _ = self.typestore.generate_msgdef(t.type, ros_version=2)
                enc, data = 'ros2msg', text.encode()
            except Exception:  # noqa: BLE001 - a type the store does not know: schemaless, as rosbag2 does
                enc, data = '', b''
            self.schemas[t.type] = self.writer.register_schema(t.type, enc, data)
        cid = self.writer.register_channel(t.name, t.serialization_format, self.schemas[t.type],
                                           {'offered_qos_profiles': qos_yaml(t.qos), 'topic_type_hash': t.type_hash})
        self.channels[t.name] = cid
        self.counts.setdefault(t.name, 0)
        return cid

    def add(self, topic: str, cid: int, log_ns: int, data, stamp_ns: int) -> None:
        self.writer.add_message(cid, log_ns, data, stamp_ns)
        self.counts[topic] += 1
        if self.start_ns is None:
            self.start_ns = log_ns
        self.end_ns = log_ns

    def flush(self) -> None:
        self.writer.flush()
        self.good = self.stream.offset

    def info(self) -> FileInfo:
        return FileInfo(self.path.name, self.start_ns or 0, self.end_ns or 0, sum(self.counts.values()),
                        dict(self.counts))

    def finish(self, bag_info: dict) -> None:
        self.writer.add_metadata('rosbag2', {'serialized_metadata': serialized_metadata(bag_info)})
        self.writer.finish()
        self.stream.close()

    def abandon(self) -> None:
        """After a write error: cut what was partly written, then close the file if there is room."""
        try:
            os.ftruncate(self.stream.fd, self.good)
        except OSError:
            pass
        self.stream.close()
        try:
            mcap_scan.close_in_place(self.path)
        except (OSError, mcap_scan.McapError):
            pass   # left unclosed: readable as it is, bag-recover closes it once there is room


class BagWriter:
    """Time-ordered, chunk-flushed rosbag2 bag (see the module docstring).

    ``topics`` maps topic -> message type; ``add_topic`` may refine a topic's offered QoS and type
    hash before its first message (the recorder does so once it has seen the publisher)."""

    def __init__(self, path, topics: dict, *, storage: str = 'mcap', compression: str = 'none',
                 expected=None, flush_s: float = 0.2, chunk_bytes: int = 4 << 20, max_bag_size: int = 0,
                 buffer_s: float = 1.0):
        if storage not in STORAGE:
            raise ValueError(f"storage must be one of {', '.join(STORAGE)}, got '{storage}'")
        if compression not in COMPRESSION:
            raise ValueError(f"compression must be one of {', '.join(COMPRESSION)}, got '{compression}'")
        if not compression_available(compression):
            raise ValueError(f"compression '{compression}' needs a package that is not installed")
        if storage == 'sqlite3' and compression != 'none':
            raise ValueError('chunk compression is an MCAP feature (storage sqlite3 takes none)')
        if flush_s <= 0 or buffer_s <= 0 or chunk_bytes <= 0 or max_bag_size < 0:
            raise ValueError('flush_s, buffer_s and chunk_bytes must be > 0, max_bag_size >= 0')
        self.path = Path(path)
        self.path.mkdir(parents=True, exist_ok=False)
        self.storage, self.compression = storage, compression
        self.typestore = msgdefs.shared()   # the store's answers, from the cache where it has them
        self.topics = {name: TopicInfo(name, typ, type_hash=self._hash(typ)) for name, typ in topics.items()}
        self.flush_ns, self.buffer_ns = int(flush_s * 1e9), int(buffer_s * 1e9)
        self.chunk_bytes, self.max_bag_size = int(chunk_bytes), int(max_bag_size)
        self._last = dict.fromkeys(expected if expected is not None else self.topics, -1)
        self._heap: list = []
        self._seq = 0
        self._max_ns = -1
        self._log_ns = -1                 # log time of the last message handed to the file
        self._chunk_start: int | None = None
        self._chunk_size = 0
        self.durable_ns = -1
        self.counts = dict.fromkeys(self.topics, 0)
        self.late = 0
        self.dropped = 0
        self.error: str | None = None
        self.closed_files: list[FileInfo] = []
        self.file = None
        self._reserve = _Reserve(self.path / '.reserve') if storage == 'mcap' else None
        self._n_chunks = 0
        self._open()
        self._hold()

    def _hold(self) -> None:
        """Keep room for DataEnd, the summary (schemas, channels, ~128 bytes per chunk index) and
        metadata.yaml."""
        if self._reserve is not None:
            self._reserve.ensure(65536 + 128 * self._n_chunks + 1024 * len(self.topics))

    def _hash(self, typ: str) -> str:
        try:
            return self.typestore.hash_rihs01(typ)
        except Exception:  # noqa: BLE001 - unknown to the store
            return ''

    def add_topic(self, name: str, msgtype: str, qos=None, type_hash: str | None = None) -> None:
        t = self.topics.get(name) or TopicInfo(name, msgtype, type_hash=self._hash(msgtype))
        if qos is not None:
            t.qos = list(qos)
        if type_hash:
            t.type_hash = type_hash
        self.topics[name] = t
        self.counts.setdefault(name, 0)

    def set_expected(self, topics) -> None:
        """The topics whose stamps hold the others back (e.g. those that have a publisher now: a
        topic nobody publishes must not stall the bag)."""
        last = self._last
        self._last = {t: last.get(t, -1) for t in topics}

    # -- files -------------------------------------------------------------------------------------
    def _open(self) -> None:
        name = f'{self.path.name}_{len(self.closed_files)}{STORAGE[self.storage]}'
        if self.storage == 'mcap':
            self.file = _McapFile(self.path / name, self.compression, self.typestore)
        else:
            self.file = _SqliteFile(self.path, self.typestore.store)

    def _roll(self) -> None:
        """Size split: close this file (time-ordered before the next one) and open the next."""
        self.closed_files.append(self.file.info())
        self.file.finish(self._metadata())
        self._n_chunks = 0
        self._open()

    def _metadata(self, extra: FileInfo | None = None) -> dict:
        files = self.closed_files + ([extra] if extra else [])
        return bag_metadata(list(self.topics.values()), files, self.storage)

    # -- writing -----------------------------------------------------------------------------------
    def write(self, topic: str, ns: int, data) -> None:
        """Take one serialized message stamped ``ns``; it reaches the file in stamp order."""
        if self.error is not None:
            self.dropped += 1
            return
        heapq.heappush(self._heap, (ns, self._seq, topic, data))
        self._seq += 1
        last = self._last
        if topic in last and ns > last[topic]:
            last[topic] = ns
        if ns > self._max_ns:
            self._max_ns = ns
        self._release(min(last.values()) if last else ns + 1)

    def _release(self, low: int) -> None:
        heap = self._heap
        upto = max(low, self._max_ns - self.buffer_ns)
        if not heap or heap[0][0] >= upto:
            return
        try:
            while heap and heap[0][0] < upto:
                ns, _, topic, data = heapq.heappop(heap)
                self._emit(topic, ns, data)
            if self._chunk_start is not None and (self._log_ns - self._chunk_start >= self.flush_ns
                                                  or self._chunk_size >= self.chunk_bytes):
                self._flush(low)
        except OSError as exc:
            self._fail(exc)

    def _emit(self, topic: str, ns: int, data) -> None:
        if ns < self._log_ns:
            self.late += 1
        log = ns if ns > self._log_ns else self._log_ns
        self._log_ns = log
        f = self.file
        cid = f.channels.get(topic)
        if cid is None:
            if topic not in self.topics:
                raise KeyError(f"topic '{topic}' was not added to the bag")
            cid = f.channel(self.topics[topic])
        f.add(topic, cid, log, data, ns)
        self.counts[topic] += 1
        if self._chunk_start is None:
            self._chunk_start = log
        self._chunk_size += nbytes(data) + 31

    def _flush(self, low: int) -> None:
        self.file.flush()
        self._n_chunks += 1
        self._hold()
        self._chunk_start, self._chunk_size = None, 0
        # every message of a publishing expected topic up to its slowest one's stamp is on disk (a
        # topic that never published, e.g. one without a publisher, does not hold this back)
        low = min((v for v in self._last.values() if v >= 0), default=low)
        self.durable_ns = max(self.durable_ns, min(self._log_ns, low - 1))
        if self.max_bag_size and self.storage == 'mcap' and self.file.stream.offset >= self.max_bag_size:
            self._roll()

    def close(self) -> None:
        """Write everything still held, close the last file and write ``metadata.yaml``."""
        if self.file is None:
            return
        try:
            if self.error is None:
                while self._heap:
                    ns, _, topic, data = heapq.heappop(self._heap)
                    self._emit(topic, ns, data)
                self.file.flush()
                self.durable_ns = max(self.durable_ns, self._log_ns)
                if self._reserve is not None:
                    self._reserve.release()       # the room held for what follows
                info = self.file.info()
                self.file.finish(self._metadata(info))
                self.closed_files.append(info)
                self.file = None
                self._write_metadata()
        except OSError as exc:
            self._fail(exc)
        self.file = None

    def _write_metadata(self) -> None:
        if self.storage == 'mcap':   # (rosbags wrote the sqlite3 bag's, version 9)
            bag_repair.write_metadata(self.path, self._metadata())

    # -- errors ------------------------------------------------------------------------------------
    def held_range(self) -> tuple[int, int] | None:
        """Log-time range of what the bag holds on disk."""
        starts = [f.start_ns for f in self.closed_files if f.message_count]
        if self.file is not None and getattr(self.file, 'start_ns', None) is not None:
            starts.append(self.file.start_ns)
        if not starts or self.durable_ns < 0:
            return None
        return min(starts), self.durable_ns

    def _fail(self, exc: OSError) -> None:
        f = self.file
        name = f.path.name if f is not None else self.path.name
        what = (exc.strerror or type(exc).__name__).lower() if isinstance(exc, OSError) else str(exc)
        held = self.held_range()
        holds = f'bag holds {mcap_scan.fmt_range(*held)}' if held else 'bag holds no message'
        self.error = f'{what} while writing {name}; {holds}'
        self.dropped += len(self._heap)
        self._heap.clear()
        if self._reserve is not None:
            self._reserve.release()               # room to close the file and write metadata.yaml
        if f is not None and self.storage == 'mcap':
            f.abandon()
        self.file = None
        try:
            if self.storage == 'mcap':
                self._write_metadata_after_failure()
        except OSError:
            pass

    def _write_metadata_after_failure(self) -> None:
        files = bag_repair.storage_files(self.path)
        if files:
            bag_repair.write_metadata(self.path, bag_repair.metadata_from_files(files))


class _SqliteFile:
    """storage sqlite3: rosbags' writer (version 9 metadata; committed at close, so a killed
    recorder loses the whole file; MCAP is the crash-safe storage)."""

    def __init__(self, path: Path, typestore):
        from rosbags.rosbag2 import StoragePlugin, Writer
        self.path = path / f'{path.name}.db3'
        path.rmdir()   # rosbags creates the directory itself
        self.w = Writer(path, version=9, storage_plugin=StoragePlugin.SQLITE3)
        self.w.open()
        self.typestore = typestore
        self.channels: dict = {}
        self.counts: dict = {}
        self.start_ns = None
        self.end_ns = None
        self.stream = None

    def channel(self, t: TopicInfo):
        from rosbags.rosbag2.metadata import parse_qos
        conn = self.w.add_connection(t.name, t.type, typestore=self.typestore,
                                     serialization_format=t.serialization_format,
                                     offered_qos_profiles=parse_qos(t.qos) if t.qos else ())
        self.channels[t.name] = conn
        self.counts.setdefault(t.name, 0)
        return conn

    def add(self, topic, conn, log_ns, data, stamp_ns):
        self.w.write(conn, log_ns, bytes(data))
        self.counts[topic] += 1
        self.start_ns = log_ns if self.start_ns is None else self.start_ns
        self.end_ns = log_ns

    def flush(self):
        pass

    def info(self) -> FileInfo:
        return FileInfo(self.path.name, self.start_ns or 0, self.end_ns or 0, sum(self.counts.values()),
                        dict(self.counts))

    def finish(self, bag_info):
        self.w.close()
