"""Closing a bag whose recorder never did, and its ``metadata.yaml`` rebuilt from the files
themselves (what ``bag-recover`` does; the counterpart of ``ros2 bag reindex``). No ROS."""
from __future__ import annotations

import os
import re
from pathlib import Path

from quad_psmc.io import mcap_scan
from quad_psmc.io.rosbag2_meta import FileInfo, TopicInfo, bag_metadata, dump_metadata, parse_qos_yaml


def storage_files(bag: Path) -> list[Path]:
    """The bag's MCAP files in split order (``bag_0``, ``bag_1``, ... ``bag_10``)."""
    def key(p: Path):
        m = re.search(r'_(\d+)\.mcap$', p.name)
        return (int(m.group(1)) if m else -1, p.name)
    return sorted((p for p in Path(bag).glob('*.mcap') if p.is_file()), key=key)


def file_info(s: mcap_scan.McapScan) -> tuple[FileInfo, list[TopicInfo]]:
    """What ``metadata.yaml`` says about one scanned file, and its topics (from its channels)."""
    topics, counts = [], {}
    for cid, ch in s.channels.items():
        meta = ch.metadata or {}
        try:
            qos = parse_qos_yaml(meta.get('offered_qos_profiles', ''))
        except Exception:  # noqa: BLE001 - unreadable QoS text: record none rather than fail
            qos = []
        topics.append(TopicInfo(ch.topic, s.type_of(cid), qos, meta.get('topic_type_hash', ''), ch.message_encoding))
        counts[ch.topic] = counts.get(ch.topic, 0) + s.counts.get(cid, 0)
    return FileInfo(s.path.name, s.start_ns or 0, s.end_ns or 0, sum(counts.values()), counts), topics


def metadata_from_files(files: list[Path]) -> dict:
    infos, topics = [], {}
    for f in files:
        info, ts = file_info(mcap_scan.scan(f, want=lambda topic: False))
        infos.append(info)
        for t in ts:
            topics.setdefault(t.name, t)
    return bag_metadata(list(topics.values()), infos, 'mcap')


def write_metadata(bag: Path, info: dict) -> None:
    """``metadata.yaml`` atomically (a crash never leaves half a file)."""
    tmp = Path(bag) / '.metadata.yaml.tmp'
    try:
        tmp.write_text(dump_metadata(info))
        os.replace(tmp, Path(bag) / 'metadata.yaml')
    except OSError:
        tmp.unlink(missing_ok=True)
        raise


def recover(bag) -> list[str]:
    """Close every unclosed MCAP file of ``bag`` (a directory or one .mcap file) and rewrite
    ``metadata.yaml``; one line per file saying what was done. Raises McapError when a file's data
    is damaged (then nothing is changed in that file)."""
    bag = Path(bag)
    files = [bag] if bag.is_file() else storage_files(bag)
    if not files:
        raise mcap_scan.McapError(f'{bag}: no .mcap file to recover')
    lines = []
    for f in files:
        before = mcap_scan.scan(f, want=lambda topic: False)
        if before.closed and not before.damage:
            lines.append(f'{f}: closed and intact ({mcap_scan.fmt_range(before.start_ns, before.end_ns)}); unchanged')
            continue
        try:
            s = mcap_scan.close_in_place(f)
        except mcap_scan.McapError as exc:
            raise mcap_scan.McapError(f'{f}: {exc}') from None
        cut = before.size - s.intact_end if s.data_end_offset is None else 0
        what = 'closed' if not before.closed else 'summary rebuilt'
        lines.append(f'{f}: {what}: {sum(s.counts.values())} messages in {len(s.chunks)} chunks, '
                     f'{mcap_scan.fmt_range(s.start_ns, s.end_ns)}'
                     + (f'; cut {cut} bytes of a partly written record' if cut else ''))
    directory = bag.parent if bag.is_file() else bag
    (directory / '.reserve').unlink(missing_ok=True)   # room a killed recorder held for closing the bag
    write_metadata(directory, metadata_from_files(storage_files(directory)))
    lines.append(f'{directory / "metadata.yaml"}: written (version 9)')
    return lines
