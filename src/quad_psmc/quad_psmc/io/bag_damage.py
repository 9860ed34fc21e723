"""What is wrong with a bag that cannot be read: its metadata.yaml, each storage file's magic,
footer, record headers and (SQLite) integrity, as one line naming the file (no ROS)."""
from __future__ import annotations

import sqlite3
from pathlib import Path

import yaml

from quad_psmc.io.bag_files import MCAP_MAGIC, SQLITE_MAGIC, load_yaml, storage_files


def diagnose_metadata(path: Path) -> tuple[Path, str] | None:
    """(file, what is wrong) with a bag directory's ``metadata.yaml`` or the files it lists."""
    meta = Path(path) / 'metadata.yaml'
    if not (Path(path).is_dir() and meta.is_file()):
        return None
    try:
        info = load_yaml(meta.read_text())
    except yaml.YAMLError as exc:
        where = getattr(exc, 'problem_mark', None)
        at = f' at line {where.line + 1}' if where is not None else ''
        return meta, f'malformed metadata.yaml (YAML error{at})'
    if not isinstance(info, dict) or not isinstance(info.get('rosbag2_bagfile_information'), dict):
        return meta, "metadata.yaml has no 'rosbag2_bagfile_information' mapping"
    listed = info['rosbag2_bagfile_information'].get('relative_file_paths')
    if not listed:
        return meta, 'metadata.yaml lists no storage files (relative_file_paths)'
    for f in listed:
        if not (Path(path) / f).is_file():
            return Path(path) / f, 'storage file listed in metadata.yaml is missing'
    return None


def diagnose(path: Path) -> tuple[Path, str] | None:
    """(damaged file, what is wrong with it), or None when nothing obvious is wrong."""
    path = Path(path)
    damage = diagnose_metadata(path)
    if damage:
        return damage
    for f in storage_files(path):
        damage = _diagnose_file(f)
        if damage:
            return f, damage
    return None


def _diagnose_file(f: Path) -> str | None:
    try:
        size = f.stat().st_size
        with f.open('rb') as fh:
            head = fh.read(16)
            if size >= 8:
                fh.seek(-8, 2)
            tail = fh.read(8)
    except OSError as exc:
        return f'cannot be read ({exc.strerror})'
    if size == 0:
        return 'empty file (0 bytes)'
    if f.suffix == '.mcap' or head.startswith(MCAP_MAGIC):
        if not head.startswith(MCAP_MAGIC):
            return f'not an MCAP file (bad magic at the start: {head[:8].hex()}; {size} bytes)'
        if tail != MCAP_MAGIC:
            return (f'truncated MCAP: no footer magic at the end ({size} bytes; the file was cut or its '
                    'writer never closed it)')
        return _walk_mcap(f, size)
    if f.suffix == '.db3' or head.startswith(SQLITE_MAGIC):
        if not head.startswith(SQLITE_MAGIC):
            return f'not an SQLite database (bad header: {head[:16]!r}; {size} bytes)'
        try:
            con = sqlite3.connect(f'file:{f}?mode=ro', uri=True)
            try:
                row = con.execute('PRAGMA quick_check').fetchone()
                con.execute('SELECT count(*) FROM messages').fetchone()
            finally:
                con.close()
        except sqlite3.Error as exc:
            return f'damaged SQLite database ({exc}; {size} bytes)'
        if row and row[0] != 'ok':
            return f'damaged SQLite database (quick_check: {row[0]}; {size} bytes)'
    return None


def _walk_mcap(f: Path, size: int) -> str | None:
    """Check every record's opcode and length (and those inside uncompressed chunks)."""
    def walk(buf, start, end, where):
        off = start
        while off < end:
            if off + 9 > end:
                return f'corrupt MCAP: record header cut at byte {where + off}'
            op, length = buf[off], int.from_bytes(buf[off + 1:off + 9], 'little')
            if not 0x01 <= op <= 0x10:
                return f'corrupt MCAP: unknown record opcode 0x{op:02x} at byte {where + off}'
            if off + 9 + length > end:
                return (f'corrupt MCAP: record (opcode 0x{op:02x}) at byte {where + off} claims {length} bytes, '
                        f'beyond its end at byte {where + end}')
            if op == 0x06 and length >= 32:       # chunk: walk its records when uncompressed
                body = off + 9
                clen = int.from_bytes(buf[body + 28:body + 32], 'little')
                comp = bytes(buf[body + 32:body + 32 + clen])
                rec = body + 32 + clen
                if comp == b'' and rec + 8 <= off + 9 + length:
                    n = int.from_bytes(buf[rec:rec + 8], 'little')
                    if rec + 8 + n > off + 9 + length:
                        return f'corrupt MCAP: chunk at byte {where + off} claims {n} record bytes beyond its end'
                    err = walk(buf, rec + 8, rec + 8 + n, where)
                    if err:
                        return err
            if op == 0x02:   # footer
                return None
            off += 9 + length
        return None
    try:
        buf = memoryview(f.read_bytes())
    except OSError as exc:
        return f'cannot be read ({exc.strerror})'
    # magic, then records up to the footer (whose magic is the last 8 bytes)
    return walk(buf, 8, size - 8, 0)
