"""A rosbag2 writer that never loses more than one segment: no ROS, rosbags only.

The bag is a standard multi-file rosbag2 bag (``bag_0.mcap``, ``bag_1.mcap``, ... and one
``metadata.yaml``), as ``ros2 bag record --max-bag-duration`` writes. Each file is written by a
``rosbags`` Writer in a hidden folder and moved into the bag when it is closed, and
``metadata.yaml`` is rewritten (atomically) after every closed file. A recorder killed at any
moment (SIGKILL) therefore leaves a readable bag holding every closed segment; only the open one
(at most ``segment_s`` of simulated time) is lost, left behind as ``.open_<i>/``.
"""
from __future__ import annotations

import os
import shutil
from pathlib import Path

import yaml
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.interfaces import ConnectionExtRosbag2
from rosbags.rosbag2.metadata import dump_qos_v8
from rosbags.typesys import Stores, get_typestore

STORAGE = {'mcap': (StoragePlugin.MCAP, '.mcap'), 'sqlite3': (StoragePlugin.SQLITE3, '.db3')}
_Dumper = getattr(yaml, 'CSafeDumper', yaml.SafeDumper)


class _SegmentWriter(Writer):
    """rosbags' Writer whose close() returns the file's metadata instead of writing it.

    rosbags dumps the metadata twice with ruamel.yaml per file (about 40 ms); a segment needs it
    once, in memory, and the bag's merged metadata.yaml is written by us with libyaml. The
    metadata is the same dict rosbags builds (rosbags 0.11, storage version 8).
    """

    def close(self) -> dict:
        duration = max(0, self.max_timestamp - self.min_timestamp)
        count = sum(self.counts.values())
        info = {
            'version': self.version,
            'storage_identifier': self.storage_plugin.name.lower(),
            'relative_file_paths': [self.storage.path.name],
            'duration': {'nanoseconds': duration},
            'starting_time': {'nanoseconds_since_epoch': self.min_timestamp},
            'message_count': count,
            'topics_with_message_count': [
                {'topic_metadata': {'name': x.topic, 'type': x.msgtype,
                                    'serialization_format': x.ext.serialization_format,
                                    'offered_qos_profiles': dump_qos_v8(x.ext.offered_qos_profiles),
                                    'type_description_hash': x.digest},
                 'message_count': self.counts[x.id]}
                for x in self.connections if isinstance(x.ext, ConnectionExtRosbag2)],
            'compression_format': '',
            'compression_mode': '',
            'files': [{'path': self.storage.path.name, 'starting_time': {'nanoseconds_since_epoch': self.min_timestamp},
                       'duration': {'nanoseconds': duration}, 'message_count': count}],
            'custom_data': None,
            'ros_distro': 'jazzy',
        }
        self.storage.close(self.version, yaml.dump(info, Dumper=_Dumper, default_flow_style=False).strip())
        self.storage = None
        return info


class SegmentedBagWriter:
    def __init__(self, path, topics: dict, storage: str = 'mcap', segment_ns: int = 1_000_000_000):
        if storage not in STORAGE:
            raise ValueError(f"storage must be one of {', '.join(STORAGE)}, got '{storage}'")
        if segment_ns <= 0:
            raise ValueError('segment length must be > 0')
        self.path = Path(path)
        self.path.mkdir(parents=True, exist_ok=False)
        self.topics = dict(topics)           # topic -> msgtype
        self.plugin, self.ext = STORAGE[storage]
        self.storage = storage
        self.segment_ns = int(segment_ns)
        self.typestore = get_typestore(Stores.ROS2_JAZZY)
        self.index = 0
        self.writer = None
        self.conns = {}
        self.closed_meta: list[dict] = []    # per closed file: its own metadata
        self.counts = dict.fromkeys(self.topics, 0)
        self._open()

    # -- segments ---------------------------------------------------------------------------------
    def _open(self):
        tmp = self.path / f'.open_{self.index}'
        self.writer = _SegmentWriter(tmp, version=8, storage_plugin=self.plugin)
        self.writer.open()
        self.conns = {t: self.writer.add_connection(t, mt, typestore=self.typestore) for t, mt in self.topics.items()}

    def _close_segment(self):
        tmp = self.path / f'.open_{self.index}'
        meta = self.writer.close()
        self.writer = None
        src = tmp / meta['relative_file_paths'][0]
        name = f'bag_{self.index}{self.ext}'
        os.replace(src, self.path / name)
        shutil.rmtree(tmp)
        meta['files'][0]['path'] = name
        meta['relative_file_paths'] = [name]
        self.closed_meta.append(meta)
        self._write_metadata()
        self.index += 1

    def _write_metadata(self):
        metas = [m for m in self.closed_meta if m['message_count'] > 0] or self.closed_meta[:1]
        starts = [m['starting_time']['nanoseconds_since_epoch'] for m in metas]
        ends = [m['starting_time']['nanoseconds_since_epoch'] + m['duration']['nanoseconds'] for m in metas]
        topics = {}
        for m in self.closed_meta:
            for t in m['topics_with_message_count']:
                name = t['topic_metadata']['name']
                entry = topics.setdefault(name, {'message_count': 0, 'topic_metadata': t['topic_metadata']})
                entry['message_count'] += t['message_count']
        info = dict(self.closed_meta[0])
        info.update({
            'starting_time': {'nanoseconds_since_epoch': min(starts)},
            'duration': {'nanoseconds': max(ends) - min(starts)},
            'message_count': sum(m['message_count'] for m in self.closed_meta),
            'topics_with_message_count': list(topics.values()),
            'relative_file_paths': [m['relative_file_paths'][0] for m in self.closed_meta],
            'files': [m['files'][0] for m in self.closed_meta],
            'ros_distro': 'jazzy',
        })
        tmp = self.path / '.metadata.yaml.tmp'
        tmp.write_text(yaml.dump({'rosbag2_bagfile_information': info}, Dumper=_Dumper, sort_keys=False))
        os.replace(tmp, self.path / 'metadata.yaml')

    # -- writing ----------------------------------------------------------------------------------
    def write(self, topic: str, ns: int, data) -> None:
        self.writer.write(self.conns[topic], ns, data)
        self.counts[topic] += 1

    def advance(self, watermark_ns: int) -> None:
        """All step data up to ``watermark_ns`` is in: close the segment once past its end."""
        if watermark_ns >= (self.index + 1) * self.segment_ns:
            self._close_segment()
            self._open()

    def close(self) -> None:
        if self.writer is not None:
            self._close_segment()


def open_segments(path) -> list[Path]:
    """Segments a killed writer left open (lost data), for the analyser to report."""
    return sorted(Path(path).glob('.open_*'))
