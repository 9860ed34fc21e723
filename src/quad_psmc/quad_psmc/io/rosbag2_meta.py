"""rosbag2 (Jazzy) bag metadata as rosbag2_storage writes it: QoS profiles and ``metadata.yaml``
version 9. No ROS.

The formats, from rosbag2 (jazzy branch):
- ``rosbag2_storage/src/rosbag2_storage/qos.cpp``: a QoS profile is a map ``history, depth,
  reliability, durability, deadline {sec, nsec}, lifespan, liveliness, liveliness_lease_duration,
  avoid_ros_namespace_conventions``; from version 9 the policies are written as the strings of
  ``rmw_qos_*_policy_to_str`` (``keep_last``, ``reliable``, ``transient_local``, ``automatic``,
  ``unknown``...), before as their integer values.
- ``rosbag2_storage/include/rosbag2_storage/yaml.hpp``: in ``metadata.yaml`` version 9,
  ``offered_qos_profiles`` is a YAML sequence of those maps (a YAML *string* up to version 8),
  with ``type_description_hash`` (RIHS01) beside it.
- ``rosbag2_storage_mcap/src/mcap_storage.cpp``: each MCAP channel carries the metadata
  ``offered_qos_profiles`` (``YAML::Dump`` of the profile list, version 9 strings) and
  ``topic_type_hash``; each file a ``rosbag2`` metadata record whose ``serialized_metadata`` is
  the bag's metadata as YAML.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import yaml

from quad_psmc.io.topics import NS_PER_S

VERSION = 9
INFINITE_NS = 2**63 - 1    # RMW_DURATION_INFINITE: {sec: 9223372036, nsec: 854775807}

# rmw enum values -> rmw_qos_*_policy_to_str (UNKNOWN -> 'unknown', as rosbag2 writes it)
HISTORY = {0: 'system_default', 1: 'keep_last', 2: 'keep_all', 3: 'unknown'}
RELIABILITY = {0: 'system_default', 1: 'reliable', 2: 'best_effort', 3: 'unknown', 4: 'best_available'}
DURABILITY = {0: 'system_default', 1: 'transient_local', 2: 'volatile', 3: 'unknown', 4: 'best_available'}
LIVELINESS = {0: 'system_default', 1: 'automatic', 2: 'manual_by_node', 3: 'manual_by_topic', 4: 'unknown',
              5: 'best_available'}
_POLICIES = {'history': HISTORY, 'reliability': RELIABILITY, 'durability': DURABILITY, 'liveliness': LIVELINESS}

_Dumper = getattr(yaml, 'CSafeDumper', yaml.SafeDumper)


def duration(ns: int) -> dict:
    ns = int(ns)
    return {'sec': ns // NS_PER_S, 'nsec': ns % NS_PER_S}


def duration_ns(d) -> int:
    return int(d.get('sec', 0)) * NS_PER_S + int(d.get('nsec', 0)) if isinstance(d, dict) else 0


def qos_profile(history='keep_last', depth=10, reliability='reliable', durability='volatile',
                deadline_ns=INFINITE_NS, lifespan_ns=INFINITE_NS, liveliness='automatic',
                lease_ns=INFINITE_NS, avoid_ros_namespace_conventions=False) -> dict:
    """One offered QoS profile in rosbag2's version-9 form (policies as strings or rmw ints)."""
    vals = {'history': history, 'reliability': reliability, 'durability': durability, 'liveliness': liveliness}
    for k, v in vals.items():
        if isinstance(v, int) and not isinstance(v, bool):
            vals[k] = _POLICIES[k].get(v, 'unknown')
        elif v not in _POLICIES[k].values():
            raise ValueError(f"QoS {k} '{v}' is not one of {', '.join(_POLICIES[k].values())}")
    return {'history': vals['history'], 'depth': int(depth), 'reliability': vals['reliability'],
            'durability': vals['durability'], 'deadline': duration(deadline_ns), 'lifespan': duration(lifespan_ns),
            'liveliness': vals['liveliness'], 'liveliness_lease_duration': duration(lease_ns),
            'avoid_ros_namespace_conventions': bool(avoid_ros_namespace_conventions)}


def normalize_qos(profile: dict) -> dict:
    """A profile read back (version 8 ints or version 9 strings) in version-9 form."""
    return qos_profile(profile.get('history', 'unknown'), profile.get('depth', 0),
                       profile.get('reliability', 'unknown'), profile.get('durability', 'unknown'),
                       duration_ns(profile.get('deadline')), duration_ns(profile.get('lifespan')),
                       profile.get('liveliness', 'unknown'), duration_ns(profile.get('liveliness_lease_duration')),
                       profile.get('avoid_ros_namespace_conventions', False))


def qos_yaml(profiles: list[dict]) -> str:
    """The MCAP channel metadata value: the profile list as ``YAML::Dump`` writes it (block style)."""
    if not profiles:
        return ''
    return yaml.dump(list(profiles), Dumper=_Dumper, sort_keys=False, default_flow_style=False).rstrip('\n')


def parse_qos_yaml(text: str) -> list[dict]:
    """Offered QoS profiles from a channel's metadata value or a version-8 metadata string."""
    if not text:
        return []
    items = yaml.safe_load(text)
    return [normalize_qos(p) for p in items] if isinstance(items, list) else []


@dataclass
class TopicInfo:
    name: str
    type: str
    qos: list = field(default_factory=list)      # version-9 profile dicts
    type_hash: str = ''
    serialization_format: str = 'cdr'

    def metadata(self) -> dict:
        return {'name': self.name, 'type': self.type, 'serialization_format': self.serialization_format,
                'offered_qos_profiles': list(self.qos), 'type_description_hash': self.type_hash}


@dataclass
class FileInfo:
    path: str
    start_ns: int
    end_ns: int
    message_count: int
    counts: dict = field(default_factory=dict)   # topic -> messages in this file

    def metadata(self) -> dict:
        return {'path': self.path, 'starting_time': {'nanoseconds_since_epoch': self.start_ns},
                'duration': {'nanoseconds': max(0, self.end_ns - self.start_ns)}, 'message_count': self.message_count}


def bag_metadata(topics: list[TopicInfo], files: list[FileInfo], storage='mcap', custom_data=None) -> dict:
    """``rosbag2_bagfile_information`` (version 9) of a bag made of ``files``, in rosbag2's key order."""
    used = [f for f in files if f.message_count > 0]
    start = min((f.start_ns for f in used), default=0)
    end = max((f.end_ns for f in used), default=0)
    counts = {t.name: 0 for t in topics}
    for f in files:
        for name, n in f.counts.items():
            counts[name] = counts.get(name, 0) + n
    return {
        'version': VERSION,
        'storage_identifier': storage,
        'duration': {'nanoseconds': max(0, end - start)},
        'starting_time': {'nanoseconds_since_epoch': start},
        'message_count': sum(f.message_count for f in files),
        'topics_with_message_count': [{'topic_metadata': t.metadata(), 'message_count': counts.get(t.name, 0)}
                                      for t in topics],
        'compression_format': '',    # MCAP chunk compression is the storage's, not rosbag2's
        'compression_mode': '',
        'relative_file_paths': [f.path for f in files],
        'files': [f.metadata() for f in files],
        'custom_data': dict(custom_data or {}),
        'ros_distro': 'jazzy',
    }


def dump_metadata(info: dict) -> str:
    """``metadata.yaml`` text."""
    return yaml.dump({'rosbag2_bagfile_information': info}, Dumper=_Dumper, sort_keys=False,
                     default_flow_style=False)


def serialized_metadata(info: dict) -> str:
    """The value of the MCAP ``rosbag2`` metadata record (``serialized_metadata``)."""
    return yaml.dump(info, Dumper=_Dumper, sort_keys=False, default_flow_style=False)


__all__ = ['FileInfo', 'TopicInfo', 'VERSION', 'bag_metadata', 'dump_metadata', 'duration', 'normalize_qos',
           'parse_qos_yaml', 'qos_profile', 'qos_yaml', 'serialized_metadata']
